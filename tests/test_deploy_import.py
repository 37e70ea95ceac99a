"""HFQL.from_fll / from_fis: an existing controller as the starting rule base, then learn."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from deploy_models import checked_states, trained

from sb3_hfql import HFQL
from sb3_hfql.deploy import DeployError, export_fis, export_fll
from sb3_hfql.deploy import files as deploy_files

HAND_WRITTEN = Path(__file__).resolve().parents[1] / "examples" / "data" / "mountain_car.fll"
MCC = "MountainCarContinuous-v0"


def fuzzylite():
    try:
        import fuzzylite
    except ImportError:
        pytest.fail("the import tests need pyfuzzylite: pip install --no-deps 'pyfuzzylite>=8'")
    return fuzzylite


def test_hand_written_fll_becomes_the_greedy_policy():
    model = HFQL.from_fll(HAND_WRITTEN, MCC, seed=0)
    assert model.policy.grid == (3, 3) and model.n_rules == 9
    engine = fuzzylite().FllImporter().from_file(HAND_WRITTEN)
    states = checked_states(model, seed=11)
    for k, variable in enumerate(engine.input_variables):
        variable.value = states[:, k]
    engine.process()
    expected = np.atleast_1d(engine.output_variable("force").value)
    actions = model.policy.act(states, 0.0)[:, 0]
    assert np.max(np.abs(actions - expected)) <= 1e-9
    assert np.ptp(actions) > 1.0


def test_imported_controller_fine_tunes():
    model = HFQL.from_fll(HAND_WRITTEN, MCC, seed=0, q_init=5.0, max_rules=30)
    before = model.policy.q.numpy().copy()
    model.learn(1500)
    assert not np.array_equal(before, model.policy.q.numpy())
    assert model.n_rules > 9, "with a budget the imported grid grows"


@pytest.mark.parametrize("suffix", [".fll", ".fis"])
@pytest.mark.parametrize("action", ["box", "discrete", "box2"])
def test_uniform_export_round_trips(suffix, action, tmp_path):
    original = trained("uniform_fql", action)
    exporter, importer = (export_fll, HFQL.from_fll) if suffix == ".fll" else (export_fis, HFQL.from_fis)
    path = exporter(original, tmp_path / f"controller{suffix}")
    model = importer(path, original.get_env(), seed=0)
    states = checked_states(original, seed=12)
    expected = original.predict(states, deterministic=True)[0]
    np.testing.assert_array_equal(model.predict(states, deterministic=True)[0], expected)
    if action == "discrete":  # the q outputs carry the q rows themselves
        n = original.policy.layout.n_roots
        np.testing.assert_array_equal(model.policy.q.numpy()[:n], original.policy.q.numpy()[:n])


def test_crisp_fis_round_trips(tmp_path):
    original = HFQL(MCC, membership="crisp", grid=(4, 3), max_rules=None, seed=0, q_init=1.0)
    original.learn(1000)
    model = HFQL.from_fis(export_fis(original, tmp_path / "table.fis"), MCC)
    assert model.policy.membership == "crisp"
    states = checked_states(original, seed=13)
    np.testing.assert_array_equal(
        model.predict(states, deterministic=True)[0], original.predict(states, deterministic=True)[0]
    )


def _edited(tmp_path, old: str, new: str, name: str = "edited.fll") -> Path:
    text = HAND_WRITTEN.read_text()
    assert old in text
    path = tmp_path / name
    path.write_text(text.replace(old, new))
    return path


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("Triangle -2.1 -1.2 -0.3", "Gaussian -1.2 0.3", "only Triangle and Rectangle inputs"),
        ("Triangle -1.2 -0.3 0.6", "Triangle -1.2 -0.2 0.6", "not set 1 of a uniform partition"),
        ("conjunction: AlgebraicProduct", "conjunction: Minimum", "use AlgebraicProduct"),
        ("defuzzifier: WeightedAverage TakagiSugeno", "defuzzifier: Centroid 100", "only WeightedAverage"),
        ("force is push\n", "force is push with 0.5\n", "weight 0.5"),
        ("  rule: if velocity is forward then force is push\n", "", "3 of the 9 combinations"),
        ("if velocity is backward", "if velocity is very backward", "no hedges"),
        ("if velocity is backward", "if speed is backward", "no input variable 'speed'"),
        ("term: push Constant 1.0", "term: push Constant 2.0", "outside the action bounds"),
        ("term: push Constant 1.0", "term: push Linear 1.0 0.0 0.0", "only Triangle and Rectangle"),
        ("range: -1.2 0.6", "range: 0.6 -1.2", "is empty"),
    ],
)
def test_unmappable_controllers_are_refused_with_the_reason(tmp_path, old, new, message):
    with pytest.raises(DeployError, match=message):
        HFQL.from_fll(_edited(tmp_path, old, new), MCC)


def test_grown_exports_and_mismatched_envs_are_refused(tmp_path):
    grown = export_fll(trained("grown_hfql", "box"), tmp_path / "grown.fll")
    with pytest.raises(DeployError, match="uniform partitions only"):
        HFQL.from_fll(grown, MCC)
    with pytest.raises(DeployError, match="2 inputs for an observation of 4"):
        HFQL.from_fll(HAND_WRITTEN, "CartPole-v1")
    with pytest.raises(DeployError, match="grid comes from"):
        HFQL.from_fll(HAND_WRITTEN, MCC, grid=5)


def test_fis_specific_refusals(tmp_path):
    fis = export_fis(trained("uniform_fql", "box"), tmp_path / "ok.fis").read_text()
    cases = [
        ("Type='sugeno'", "Type='mamdani'", "only Type='sugeno'"),
        ("AndMethod='prod'", "AndMethod='min'", "only AndMethod='prod'"),
        ("'trimf'", "'gaussmf'", "only trimf, trapmf"),
        (") : 1", ") : 2", "connection 2"),
    ]
    for old, new, message in cases:
        path = tmp_path / "bad.fis"
        path.write_text(fis.replace(old, new, 1))
        with pytest.raises(DeployError, match=message):
            HFQL.from_fis(path, MCC)


def test_files_are_read_like_exports(tmp_path, monkeypatch):
    with pytest.raises(DeployError, match="does not exist"):
        HFQL.from_fll(tmp_path / "missing.fll", MCC)
    with pytest.raises(DeployError, match="is a folder"):
        HFQL.from_fll(tmp_path, MCC)
    fifo = tmp_path / "pipe.fll"
    os.mkfifo(fifo)
    with pytest.raises(DeployError, match="not a regular file"):
        HFQL.from_fll(fifo, MCC)  # refused without blocking on the pipe
    monkeypatch.setattr(deploy_files, "MAX_CONTROLLER_BYTES", 100)
    with pytest.raises(DeployError, match="larger than 100 bytes"):
        HFQL.from_fll(HAND_WRITTEN, MCC)
    monkeypatch.undo()
    binary = tmp_path / "binary.fll"
    binary.write_bytes(b"Engine: x\n\xff\xfe")
    with pytest.raises(DeployError, match="not UTF-8"):
        HFQL.from_fll(binary, MCC)


def test_discrete_controller_of_action_indices(tmp_path):
    text = HAND_WRITTEN.read_text()
    for old, new in [
        ("Constant -1.0", "Constant 0"),
        ("Constant 0.0", "Constant 1"),
        ("Constant 1.0", "Constant 2"),
    ]:
        text = text.replace(old, new)
    path = tmp_path / "discrete.fll"
    path.write_text(text)
    model = HFQL.from_fll(path, "sb3_hfql/PaperMountainCarDiscrete-v0", seed=0)
    states = checked_states(model, seed=14)
    actions = model.predict(states, deterministic=True)[0]
    velocity = states[:, 1]
    # where one velocity set dominates, its rule's action is the argmax of the blended q
    np.testing.assert_array_equal(actions[velocity < -0.06], 0)
    np.testing.assert_array_equal(actions[velocity > 0.06], 2)
    path.write_text(text.replace("Constant 2", "Constant 7"))
    with pytest.raises(DeployError, match="not an action index 0..2"):
        HFQL.from_fll(path, "sb3_hfql/PaperMountainCarDiscrete-v0")


def test_fis_written_by_fuzzylite_imports_as_the_fll(tmp_path):
    """fuzzylite's own FIS exporter (don't-care 0 indices, 17-decimal numbers) reads back as the .fll."""
    import shutil
    import subprocess

    tool = shutil.which("fuzzylite")
    if tool is None:
        pytest.fail("this test needs the fuzzylite command-line tool: apt-get install fuzzylite")
    fis = tmp_path / "hand.fis"
    subprocess.run(
        [tool, "-i", str(HAND_WRITTEN), "-if", "fll", "-of", "fis", "-o", str(fis), "-decimals", "17"],
        check=True,
    )
    assert "0.00000000000000000 1.00000000000000000 ," in fis.read_text()  # position: any
    from_fis = HFQL.from_fis(fis, MCC, seed=0)
    from_fll = HFQL.from_fll(HAND_WRITTEN, MCC, seed=0)
    states = checked_states(from_fll, seed=15)
    np.testing.assert_array_equal(
        from_fis.predict(states, deterministic=True)[0], from_fll.predict(states, deterministic=True)[0]
    )


def test_imported_model_saves_and_exports_like_any_other(tmp_path):
    model = HFQL.from_fll(HAND_WRITTEN, MCC, seed=0)
    states = checked_states(model, seed=16)
    expected = model.predict(states, deterministic=True)[0]
    model.save(tmp_path / "imported.zip")
    np.testing.assert_array_equal(
        HFQL.load(tmp_path / "imported.zip").predict(states, deterministic=True)[0], expected
    )
    model.export(tmp_path / "imported")
    again = HFQL.from_export(tmp_path / "imported.json")
    np.testing.assert_array_equal(again.predict(states, deterministic=True)[0], expected)
