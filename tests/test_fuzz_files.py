"""Fuzzing the loaders: mutated, re-signed exports and SB3 zips never crash the process.

Hypothesis mutates valid files' arrays (values, indices, counts, shapes with a matching
manifest) and settings (the JSON's hyperparameters and counters, the zip's ``data``), re-signs
them (per-array sha256, the JSON checksum) and writes them all; one child process then loads
each and predicts on observations inside and outside the bounds, printing one status line per
case. Each case must raise a ValueError or predict finite, in-bounds actions. A signal, an
uncaught exception or a hang of the child fails the test and names the case it was on.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch as th
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from sb3_hfql import HFQL
from tests.conftest import Point2DEnv
from tests.crafting import export_arrays, resign, with_zip_state

CASES_PER_RUN = 100
# The test command runs 2 examples from a fixed seed (hypothesis's first example is its simplest,
# the no-op mutations), so that CI is reproducible. `make fuzz` (SB3_HFQL_FUZZ_EXAMPLES=N) explores:
# N examples of fresh random cases.
FUZZ_EXAMPLES = os.environ.get("SB3_HFQL_FUZZ_EXAMPLES", "")
EXAMPLES = int(FUZZ_EXAMPLES) if FUZZ_EXAMPLES else 2
CHILD_TIMEOUT = 600

CHILD = r"""
import json, sys
import numpy as np
from sb3_hfql import HFQL

cases = json.loads(open(sys.argv[1]).read())
rng = np.random.default_rng(0)
for k, case in enumerate(cases):
    print("START", k, flush=True)
    try:
        if case["kind"] == "export":
            model = HFQL.from_export(case["path"])
        else:
            model = HFQL.load(case["path"])
    except ValueError:
        print("REFUSED", k, flush=True)
        continue
    except BaseException as error:
        print("ERROR", k, "load:", type(error).__name__, str(error)[:300].replace("\n", " "), flush=True)
        continue
    try:
        low, high = model.policy.obs_low.numpy(), model.policy.obs_high.numpy()
        span = high - low
        obs = rng.uniform(low - 0.5 * span, high + 0.5 * span, size=(64, low.shape[0])).astype(np.float32)
        problems = []
        for deterministic in (True, False):
            actions, _ = model.predict(obs, deterministic=deterministic)
            actions = np.asarray(actions, dtype=np.float64)
            space = model.action_space
            if not np.isfinite(actions).all():
                problems.append("non-finite action")
            elif hasattr(space, "n"):
                if not ((actions >= space.start) & (actions < space.start + space.n)).all():
                    problems.append(f"action outside Discrete({space.n})")
            elif not ((actions >= space.low) & (actions <= space.high)).all():
                problems.append("action outside the Box")
        print("BAD" if problems else "OK", k, "; ".join(problems), flush=True)
    except BaseException as error:
        print("ERROR", k, "predict:", type(error).__name__, str(error)[:300].replace("\n", " "), flush=True)
print("DONE", flush=True)
"""


@pytest.fixture(scope="module")
def bases(grown, tmp_path_factory):
    """Valid files to mutate: (name, arrays, document, zip bytes' source path)."""
    root = tmp_path_factory.mktemp("fuzz-bases")
    models = {
        "grown-triangular": grown,
        "grown-crisp-discrete": HFQL(
            "MountainCar-v0", variant="HQL", max_rules=20, min_samples=3, expansion_policy="td_error", seed=0
        ).learn(3000),
        "uniform-box-2d": HFQL(Point2DEnv(), grid=3, seed=0).learn(200),
    }
    out = []
    for name, model in models.items():
        json_path, npz_path = model.export(root / name)
        model.save(root / f"{name}.zip")
        out.append((name, export_arrays(npz_path), json.loads(json_path.read_text()), root / f"{name}.zip"))
    return out


INT_VALUES = st.one_of(
    st.integers(-3, 3),
    st.integers(0, 300),
    st.sampled_from([2**31, 2**62, 2**63 - 1, -(2**63), -(2**31)]),
)
FLOAT_VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from(
        [0.0, -0.0, 0.5, 1.0, 3.0, -1.0, 2.0**18, 2.0**19, 2.0**20, 2.0**21, 1e308, 5e-324, 1e-310, 1e-300]
    ),
)
HYPERPARAMETERS = {
    "max_rules": [None, 0, 4, 9, 19, 20, 25, 30, 31, 100, 10**7, 2.5, "25"],
    "grid": [2, 3, 4, [3, 3], [2, 3], [2, 2], 1, 10**5],
    "membership": ["crisp", "triangular", "fuzzy"],
    "q_init": [0.0, -1e308, 1e308, 100.0],
    "action_centres": [None, 2, 3, 5, [[-1.0, 1.0]], [[0.0]], 10**6],
    "observation_bounds": [None, [-1.0, 1.0], [[0.0, 0.0], [1.0, 1.0]], [1.0, -1.0], [0.0, 5e-324]],
    "gamma": [0.0, 0.99, 1.0, -0.1],
    "split_dims": ["all", "widest", "diagonal"],
}
TRAINING = {"num_timesteps": [0, -1, 2**63, 10**30], "n_envs": [1, 0, 10**6], "episode_num": [0, -5]}


def _mutate_arrays(data, arrays: dict[str, np.ndarray]) -> list[str]:
    """Change one array (a value at an index, or its shape); returns what was done."""
    name = data.draw(st.sampled_from(sorted(arrays)))
    array = arrays[name]
    if data.draw(st.integers(0, 9)) == 0 and array.ndim >= 1:  # a new shape, declared in the manifest
        rows = max(array.shape[0] + data.draw(st.integers(-3, 3)), 0)
        arrays[name] = np.resize(array, (rows, *array.shape[1:])).astype(array.dtype)
        return [f"{name} resized to {arrays[name].shape}"]
    if array.size == 0:
        return []
    index = data.draw(st.integers(0, array.size - 1))
    if array.dtype.kind == "f":
        value = data.draw(FLOAT_VALUES)
    elif array.dtype.kind == "u":
        value = data.draw(st.integers(0, 255))
    else:
        value = data.draw(INT_VALUES)
    flat = array.reshape(-1)
    flat[index] = value
    return [f"{name}.flat[{index}] = {value!r}"]


def _draw_mutations(data, arrays: dict[str, np.ndarray], settings_: dict) -> list[str]:
    done: list[str] = []
    for _ in range(data.draw(st.integers(1, 4))):
        if data.draw(st.integers(0, 4)) == 0:
            table = data.draw(st.sampled_from(["hyperparameters", "training"]))
            choices = HYPERPARAMETERS if table == "hyperparameters" else TRAINING
            key = data.draw(st.sampled_from(sorted(choices)))
            value = data.draw(st.sampled_from(choices[key]))
            settings_.setdefault(table, {})[key] = value
            done.append(f"{table}.{key} = {value!r}")
        else:
            done += _mutate_arrays(data, arrays)
    return done


def _write_export(base, folder: Path, data) -> tuple[dict, str]:
    name, arrays, document, _ = base
    arrays = {key: value.copy() for key, value in arrays.items()}
    document = json.loads(json.dumps(document))
    changes: dict[str, dict] = {}
    done = _draw_mutations(data, arrays, changes)
    for table, values in changes.items():
        document[table].update(values)
    json_path = folder / "m.json"
    json_path.write_text(json.dumps(document))
    resign(json_path, folder / "m.npz", arrays)
    return {"kind": "export", "path": str(json_path)}, f"{name} export: {done}"


def _write_zip(base, folder: Path, data) -> tuple[dict, str]:
    name, arrays, _, zip_path = base
    arrays = {key: value.copy() for key, value in arrays.items()}
    changes: dict[str, dict] = {}
    done = _draw_mutations(data, arrays, changes)
    with zipfile.ZipFile(zip_path) as archive:
        saved = json.loads(archive.read("data"))
    for key, value in changes.get("hyperparameters", {}).items():
        saved[key] = value  # plain values; SB3 reads them as they are
    state = {key: th.from_numpy(value) for key, value in arrays.items()}
    target = with_zip_state(zip_path, folder / "m.zip", state, data=json.dumps(saved).encode())
    return {"kind": "zip", "path": str(target)}, f"{name} zip: {done}"


def _run_child(cases: list[dict], folder: Path) -> list[str]:
    listing = folder / "cases.json"
    listing.write_text(json.dumps(cases))
    try:
        result = subprocess.run(
            [sys.executable, "-c", CHILD, str(listing)],
            capture_output=True,
            text=True,
            timeout=CHILD_TIMEOUT,
        )
    except subprocess.TimeoutExpired as error:
        out = error.stdout.decode() if isinstance(error.stdout, bytes) else (error.stdout or "")
        return [*out.splitlines(), f"TIMEOUT after {CHILD_TIMEOUT} s"]
    lines = result.stdout.splitlines()
    if result.returncode != 0 or not lines or lines[-1] != "DONE":
        lines.append(f"EXIT {result.returncode}: {result.stderr[-2000:]}")
    return lines


def _verdict(lines: list[str], descriptions: list[str]) -> tuple[list[str], dict[str, int]]:
    """The failures (with the case each happened on) and a count of outcomes."""
    failures, outcomes, current = [], {"OK": 0, "REFUSED": 0}, None
    for line in lines:
        word, _, rest = line.partition(" ")
        if word == "START":
            current = int(rest)
        elif word in outcomes:
            outcomes[word] += 1
            current = None
        elif word in ("BAD", "ERROR"):
            k = int(rest.split()[0])
            failures.append(f"case {k} ({descriptions[k]}): {line}")
            current = None
        elif word in ("EXIT", "TIMEOUT") and current is not None:
            failures.append(f"the child died on case {current} ({descriptions[current]}): {line}")
        elif word in ("EXIT", "TIMEOUT"):
            failures.append(f"the child died between cases: {line}")
    return failures, outcomes


@pytest.mark.parametrize("kind", ["export", "zip"])
@settings(
    max_examples=EXAMPLES,
    derandomize=not FUZZ_EXAMPLES,
    database=None,
    deadline=None,
    phases=[Phase.explicit, Phase.generate],  # no shrinking: a failure names its case already
    suppress_health_check=list(HealthCheck),
)
@given(data=st.data())
def test_mutated_files_never_crash_the_loader(bases, tmp_path_factory, kind, data):
    root = tmp_path_factory.mktemp(f"fuzz-{kind}")
    write = _write_export if kind == "export" else _write_zip
    cases, descriptions = [], []
    for k in range(CASES_PER_RUN):
        folder = root / f"case{k}"
        folder.mkdir()
        base = bases[data.draw(st.integers(0, len(bases) - 1))]
        case, description = write(base, folder, data)
        cases.append(case)
        descriptions.append(description)
    failures, outcomes = _verdict(_run_child(cases, root), descriptions)
    print(f"{kind}: {outcomes['OK']} loaded and predicted, {outcomes['REFUSED']} refused")
    assert failures == []
    assert outcomes["OK"] + outcomes["REFUSED"] == CASES_PER_RUN
