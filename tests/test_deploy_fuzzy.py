"""The fuzzylite FLL and MATLAB FIS exports, checked by other engines.

FLL: pyfuzzylite 8 loads the file and processes the states. FIS: the fuzzylite 6 command-line
tool (Debian's ``fuzzylite`` package) reads the .fis with its FIS importer and writes it back as
FLL with 17 decimals, which pyfuzzylite then processes: so the check covers how a FIS reader
understands the file, at full precision. (Evaluated by the fuzzylite 6 C++ engine itself the
actions agree within 2e-6, because that engine compares numbers with a tolerance of 1e-6.)
"""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest
from deploy_models import KINDS, checked_states, reference_actions, relative_deviation, trained

from sb3_hfql.deploy import DeployError, export_fis, export_fll, fuzzy_system, greedy_controller


def fuzzylite():
    try:
        import fuzzylite
    except ImportError:
        pytest.fail("the FLL/FIS export tests need pyfuzzylite: pip install --no-deps 'pyfuzzylite>=8'")
    return fuzzylite


def fuzzylite_tool() -> str:
    found = shutil.which("fuzzylite")
    if found is None:
        pytest.fail("the FIS export test needs the fuzzylite command-line tool: apt-get install fuzzylite")
    return found


def engine_outputs(path, states: np.ndarray) -> np.ndarray:
    """pyfuzzylite's outputs (n, outputs) for the engine in an FLL file, all states at once."""
    fl = fuzzylite()
    engine = fl.FllImporter().from_file(path)
    assert len(engine.input_variables) == states.shape[1]
    for k, variable in enumerate(engine.input_variables):
        variable.value = states[:, k]
    with np.errstate(divide="ignore", invalid="ignore"):  # trapmf [s s e e]: 0/0 on a branch not taken
        engine.process()
    return np.stack([np.atleast_1d(v.value) for v in engine.output_variables], axis=1)


def check_actions(model, outputs: np.ndarray, states: np.ndarray, what: str) -> None:
    expected = reference_actions(model, states)
    if model.policy.discrete:
        assert outputs.shape[1] == model.action_space.n
        np.testing.assert_array_equal(
            np.argmax(outputs, axis=1), model.predict(states, deterministic=True)[0]
        )
        assert len(np.unique(expected)) > 1
    else:
        deviation = relative_deviation(outputs, expected)
        print(f"{what}: max relative deviation {deviation:.3g}")
        assert deviation <= 1e-9
        assert np.ptp(expected) > 0.1


@pytest.mark.parametrize("action", ["box", "discrete", "box2"])
@pytest.mark.parametrize("kind", KINDS)
def test_fll_export_acts_as_predict(kind, action, tmp_path):
    model = trained(kind, action)
    states = checked_states(model, seed=5)
    path = export_fll(model, tmp_path / "controller.fll")
    check_actions(model, engine_outputs(path, states), states, f"FLL {kind} {action}")


@pytest.mark.parametrize("action", ["box", "discrete", "box2"])
@pytest.mark.parametrize("kind", KINDS)
def test_fis_export_acts_as_predict(kind, action, tmp_path):
    model = trained(kind, action)
    states = checked_states(model, seed=7, outside=False)  # fuzzylite reads a FIS input range as unlocked
    path = export_fis(model, tmp_path / "controller.fis")
    converted = tmp_path / "converted.fll"
    run = subprocess.run(
        [
            fuzzylite_tool(),
            "-i",
            str(path),
            "-if",
            "fis",
            "-o",
            str(converted),
            "-of",
            "fll",
            "-decimals",
            "17",
        ],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0 and converted.exists(), run.stderr
    check_actions(model, engine_outputs(converted, states), states, f"FIS {kind} {action}")


def test_fll_text_carries_grown_rules_and_weights(tmp_path):
    model = trained("grown_hfql", "box")
    text = export_fll(model, tmp_path / "grown.fll", input_names=["position", "velocity"]).read_text()
    assert "InputVariable: position" in text and "defuzzifier: WeightedAverage" in text
    assert text.count("  rule: ") == model.n_rules
    assert " with 0.5" in text, "the grown children's weights are in the rules"
    fis = export_fis(model, tmp_path / "grown.fis").read_text()
    assert "Type='sugeno'" in fis and f"NumRules={model.n_rules}" in fis
    crisp = export_fis(trained("crisp_hql", "box"), tmp_path / "crisp.fis").read_text()
    assert "'trapmf'" in crisp


def test_discrete_exports_one_output_per_candidate(tmp_path):
    model = trained("grown_hfql", "discrete")
    system = fuzzy_system(greedy_controller(model, action_names=["left", "idle", "right"]))
    assert [v.name for v in system.outputs] == ["left", "idle", "right"]
    assert "the index of the largest output" in system.description


def test_fuzzy_exports_refuse_what_they_cannot_carry(tmp_path):
    model = trained("uniform_fql", "box")
    with pytest.raises(DeployError, match="ending in .fll"):
        export_fll(model, tmp_path / "controller.fis")
    with pytest.raises(DeployError, match="ending in .fis"):
        export_fis(model, tmp_path / "controller.fll")
    with pytest.raises(DeployError, match="must differ"):
        export_fll(model, tmp_path / "controller.fll", input_names=["x", "x"])
    with pytest.raises(DeployError, match="'is' is a word of fuzzylite's rule language"):
        export_fis(model, tmp_path / "controller.fis", input_names=["position", "is"])
    controller = greedy_controller(model)
    heavy = controller.rules[0].__class__(**{**controller.rules[0].__dict__, "weight": 2.0})
    with pytest.raises(DeployError, match=r"weight of 2.0 is outside \(0, 1\]"):
        fuzzy_system(controller.__class__(**{**controller.__dict__, "rules": (heavy, *controller.rules[1:])}))


@pytest.mark.parametrize("action", ["box", "discrete"])
@pytest.mark.parametrize("suffix", [".fll", ".fis"])
def test_fuzzylite_cpp_engine_runs_the_exports(suffix, action, tmp_path):
    """fuzzylite 6's C++ engine evaluates both files as well; it compares numbers with a tolerance of
    1e-6 (fuzzylite::macheps), so it agrees to about that at the terms' vertices and cell edges."""
    model = trained("grown_hfql", action)
    states = checked_states(model, seed=8, outside=False)
    path = (export_fll if suffix == ".fll" else export_fis)(model, tmp_path / f"controller{suffix}")
    inputs = tmp_path / "states.fld"
    lines = [" ".join(f"x{k}" for k in range(states.shape[1]))]
    lines += [" ".join(repr(float(v)) for v in row) for row in states]
    inputs.write_text("\n".join(lines) + "\n")
    outputs = tmp_path / "outputs.fld"
    command = [fuzzylite_tool(), "-i", str(path), "-if", suffix[1:], "-of", "fld", "-d", str(inputs)]
    command += ["-o", str(outputs), "-decimals", "17", "-dheader", "false", "-dinputs", "false"]
    run = subprocess.run(command, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    values = np.loadtxt(outputs, ndmin=2)
    expected = reference_actions(model, states)
    if model.policy.discrete:
        assert np.mean(np.argmax(values, axis=1) == expected) >= 0.999
    else:
        assert relative_deviation(values, expected) <= 1e-5
        assert np.mean(np.abs(values - expected) <= 1e-9) >= 0.999
