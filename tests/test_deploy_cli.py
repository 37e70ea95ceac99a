"""`sb3-hfql export MODEL OUT` picks the deploy format from OUT's suffix."""

from __future__ import annotations

import json

import numpy as np
import pytest
from deploy_models import trained

from sb3_hfql.cli import main
from sb3_hfql.deploy import greedy_controller


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    path = tmp_path_factory.mktemp("deploy_cli") / "grown.zip"
    trained("grown_hfql", "box").save(path)
    return path


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("suffix", [".c", ".onnx", ".fll", ".fis"])
def test_export_writes_the_format_of_the_suffix(saved, suffix, tmp_path, capsys):
    out = tmp_path / f"controller{suffix}"
    code, stdout, stderr = run(capsys, "export", saved, out, "--input-names", "position,velocity")
    assert code == 0, stderr
    assert out.exists() and "greedy controller" in stdout
    written = sorted(p.name for p in tmp_path.iterdir())
    assert written == (["controller.c", "controller.h"] if suffix == ".c" else [out.name])
    if suffix in (".c", ".fll", ".fis"):
        assert "position" in out.read_text()
    else:
        import onnx

        onnx.checker.check_model(onnx.load(str(out)))


def test_export_to_other_names_keeps_json_and_npz(saved, tmp_path, capsys):
    code, stdout, stderr = run(capsys, "export", saved, tmp_path / "model.npz")
    assert code == 0, stderr
    assert json.loads((tmp_path / "model.json").read_text())["format"]
    assert (tmp_path / "model.npz").exists()


@pytest.mark.parametrize(
    ("name", "hint"),
    [("controller.h", "writes the .h header beside it"), ("controller.fcl", "fuzzylite -i OUT.fll -of fcl")],
)
def test_export_refuses_a_suffix_it_does_not_write(saved, name, hint, tmp_path, capsys):
    code, stdout, stderr = run(capsys, "export", saved, tmp_path / name)
    assert code == 2
    assert "is not a format sb3-hfql writes" in stderr and hint in stderr
    assert not list(tmp_path.iterdir())


def test_export_refuses_wrong_name_counts(saved, tmp_path, capsys):
    code, stdout, stderr = run(capsys, "export", saved, tmp_path / "c.fll", "--input-names", "position")
    assert code == 2 and "input_names needs 2 names" in stderr


def test_exported_controller_is_the_loaded_models(saved, tmp_path, capsys):
    from sb3_hfql import HFQL

    assert run(capsys, "export", saved, tmp_path / "c.fll")[0] == 0
    loaded = greedy_controller(HFQL.load(saved))
    original = greedy_controller(trained("grown_hfql", "box"))
    np.testing.assert_array_equal(loaded.arrays()["consequent"], original.arrays()["consequent"])


def test_names_are_refused_for_json_exports(saved, tmp_path, capsys):
    code, stdout, stderr = run(capsys, "export", saved, tmp_path / "model", "--input-names", "p,v")
    assert code == 2 and "name a deploy format's variables" in stderr
