"""Fuzzing the FLL and FIS importers: mutated controller files never crash HFQL.from_fll/from_fis.

Hypothesis mutates a valid hand-written FLL file and a valid exported FIS file line by line
(numbers replaced by extreme or non-finite ones, lines dropped, duplicated, truncated or swapped,
tokens replaced by junk). Each case must raise a ValueError (a DeployError names the problem)
or give a model whose greedy actions on states inside and outside the bounds are finite and
inside the action space. Like tests/test_fuzz_files.py, the test command runs a fixed number of
examples from a fixed seed; SB3_HFQL_FUZZ_EXAMPLES=N explores N fresh random ones.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import pytest
from deploy_models import trained
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sb3_hfql import HFQL
from sb3_hfql.deploy import export_fis

FUZZ_EXAMPLES = os.environ.get("SB3_HFQL_FUZZ_EXAMPLES", "")
EXAMPLES = int(FUZZ_EXAMPLES) if FUZZ_EXAMPLES else 40
HAND_WRITTEN = Path(__file__).resolve().parents[1] / "examples" / "data" / "mountain_car.fll"
MCC = "MountainCarContinuous-v0"
NUMBER = re.compile(r"-?[0-9]+(\.[0-9]+)?(e-?[0-9]+)?")
ODD_NUMBERS = ["nan", "inf", "-inf", "1e308", "-1e308", "0", "-0.0", "5e-324", "1e-12", "3", "-1", "99999999"]
JUNK = [
    "",
    " ",
    "[",
    "]",
    "'",
    ":",
    "=",
    "is",
    "and",
    "with",
    "then",
    "if",
    "0",
    "-",
    "\t",
    "é",
    ",",
    "(",
    ")",
]

mutation = st.one_of(
    st.tuples(st.just("number"), st.integers(0, 10_000), st.sampled_from(ODD_NUMBERS)),
    st.tuples(st.just("drop"), st.integers(0, 10_000), st.just("")),
    st.tuples(st.just("duplicate"), st.integers(0, 10_000), st.just("")),
    st.tuples(st.just("truncate"), st.integers(0, 10_000), st.just("")),
    st.tuples(st.just("swap"), st.integers(0, 10_000), st.just("")),
    st.tuples(st.just("token"), st.integers(0, 10_000), st.sampled_from(JUNK)),
)


def mutate(text: str, mutations) -> str:
    lines = text.splitlines()
    for kind, at, value in mutations:
        if not lines:
            break
        n = at % len(lines)
        line = lines[n]
        if kind == "number":
            found = list(NUMBER.finditer(line))
            if found:
                hit = found[at % len(found)]
                lines[n] = line[: hit.start()] + value + line[hit.end() :]
        elif kind == "drop":
            del lines[n]
        elif kind == "duplicate":
            lines.insert(n, line)
        elif kind == "truncate":
            lines[n] = line[: at % (len(line) + 1)]
        elif kind == "swap":
            m = (at // 7) % len(lines)
            lines[n], lines[m] = lines[m], lines[n]
        else:
            tokens = line.split(" ")
            tokens[at % len(tokens)] = value
            lines[n] = " ".join(tokens)
    return "\n".join(lines) + "\n"


def check_case(importer, path: Path) -> None:
    try:
        model = importer(path, MCC, seed=0)
    except ValueError:
        return
    low, high = model.policy.obs_low.numpy(), model.policy.obs_high.numpy()
    rng = np.random.default_rng(0)
    states = rng.uniform(low - 0.2 * (high - low), high + 0.2 * (high - low), size=(200, low.shape[0]))
    actions = model.predict(states, deterministic=True)[0]
    assert np.isfinite(actions).all()
    assert (actions >= model.action_space.low).all() and (actions <= model.action_space.high).all()


@pytest.fixture(scope="module")
def fis_text(tmp_path_factory) -> str:
    return export_fis(trained("uniform_fql", "box"), tmp_path_factory.mktemp("fuzz") / "u.fis").read_text()


FUZZ_SETTINGS = settings(
    max_examples=EXAMPLES,
    derandomize=not FUZZ_EXAMPLES,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


@FUZZ_SETTINGS
@given(mutations=st.lists(mutation, min_size=1, max_size=4))
def test_mutated_fll_files_are_refused_or_act_in_bounds(mutations, tmp_path):
    path = tmp_path / "mutated.fll"
    path.write_text(mutate(HAND_WRITTEN.read_text(), mutations))
    check_case(HFQL.from_fll, path)


@FUZZ_SETTINGS
@given(mutations=st.lists(mutation, min_size=1, max_size=4))
def test_mutated_fis_files_are_refused_or_act_in_bounds(fis_text, mutations, tmp_path):
    path = tmp_path / "mutated.fis"
    path.write_text(mutate(fis_text, mutations))
    check_case(HFQL.from_fis, path)
