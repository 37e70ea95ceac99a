"""The C99 export: gcc builds it with -Wall -Werror, and a driver acts as predict does."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from deploy_models import KINDS, random_states, reference_actions, relative_deviation, trained

from sb3_hfql.deploy import DeployError, export_c, greedy_controller

DRIVER = r"""
#include <stdio.h>
#include "controller.h"
int main(int argc, char **argv)
{
    double observation[CONTROLLER_N_INPUTS], action[CONTROLLER_N_OUTPUTS];
    FILE *in, *out;
    if (argc != 3) return 1;
    in = fopen(argv[1], "rb");
    out = fopen(argv[2], "wb");
    if (!in || !out) return 1;
    while (fread(observation, sizeof(double), CONTROLLER_N_INPUTS, in) == CONTROLLER_N_INPUTS) {
        if (controller_act(observation, action) != 0) action[0] = -99.0;
        fwrite(action, sizeof(double), CONTROLLER_N_OUTPUTS, out);
    }
    fclose(in);
    fclose(out);
    return 0;
}
"""


def compiler() -> str:
    found = shutil.which("gcc") or shutil.which("cc")
    if found is None:
        pytest.fail("the C export test needs a C compiler: install gcc (Debian: apt-get install gcc)")
    return found


def run_exported(model, states: np.ndarray, folder: Path) -> np.ndarray:
    """Export model to folder/controller.c, build it with a driver, run it on states."""
    source, header = export_c(model, folder / "controller.c")
    assert header == folder / "controller.h" and header.exists()
    (folder / "driver.c").write_text(DRIVER)
    program = folder / "driver"
    flags = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror", "-O2"]
    build = subprocess.run(
        [compiler(), *flags, "-o", str(program), str(folder / "driver.c"), str(source)],
        capture_output=True,
        text=True,
    )
    assert build.returncode == 0, build.stderr
    (folder / "states.bin").write_bytes(np.ascontiguousarray(states, dtype=np.float64).tobytes())
    subprocess.run([str(program), str(folder / "states.bin"), str(folder / "actions.bin")], check=True)
    width = 1 if model.policy.discrete else model.action_space.shape[0]
    return np.frombuffer((folder / "actions.bin").read_bytes(), dtype=np.float64).reshape(-1, width)


@pytest.mark.parametrize("action", ["box", "discrete", "box2"])
@pytest.mark.parametrize("kind", KINDS)
def test_c_export_acts_as_predict(kind, action, tmp_path):
    model = trained(kind, action)
    inside = random_states(model, 10_000, seed=1)
    outside = random_states(model, 1_000, seed=2, outside=0.2)  # predict clips these onto the bounds
    states = np.concatenate([inside, outside])
    actions = run_exported(model, states, tmp_path)
    expected = reference_actions(model, states)
    if model.policy.discrete:
        predicted = model.predict(states, deterministic=True)[0]
        np.testing.assert_array_equal(expected, predicted)
        np.testing.assert_array_equal(actions[:, 0].astype(np.int64), predicted)
        assert len(np.unique(predicted)) > 1, "a constant policy would not test the argmax"
    else:
        predicted = model.predict(states, deterministic=True)[0]
        np.testing.assert_array_equal(expected.astype(predicted.dtype), predicted)
        deviation = relative_deviation(actions, expected)
        print(f"C {kind} {action}: max relative deviation {deviation:.3g}")
        assert deviation <= 1e-9
        np.testing.assert_array_equal(actions.astype(predicted.dtype), predicted)
        assert np.ptp(expected) > 0.1, "a constant policy would not test the blend"


def test_c_export_describes_the_model(tmp_path):
    model = trained("grown_hfql", "box")
    controller = greedy_controller(model)
    assert controller.match == "list" and controller.n_splits > 0
    assert len(controller.rules) == model.n_rules
    assert any(rule.weight != 1.0 for rule in controller.rules), "grown rules carry weights"
    source, header = export_c(model, tmp_path / "mcc.c")
    text = source.read_text()
    assert "int mcc_act(" in text and f"#define N_RULES {model.n_rules}" in text
    assert "MCC_N_INPUTS 2" in header.read_text()
    uniform = greedy_controller(trained("uniform_fql", "box"))
    assert uniform.match == "grid" and uniform.n_splits == 0


def test_c_export_refuses_bad_names(tmp_path):
    model = trained("uniform_fql", "box")
    with pytest.raises(DeployError, match="ending in .c"):
        export_c(model, tmp_path / "controller.txt")
    with pytest.raises(DeployError, match="not a C identifier"):
        export_c(model, tmp_path / "controller.c", name="2 bad")
    with pytest.raises(DeployError, match="input_names needs 2 names"):
        export_c(model, tmp_path / "controller.c", input_names=["position"])
    assert not list(tmp_path.iterdir()), "a refused export writes nothing"
