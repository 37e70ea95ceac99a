"""A crafted rule base with a hole: every engine acts on an empty match set as predict does.

Validation does not prove coverage (see kernels.find_match_set), so a crafted file can leave a
region where no rule fires. There predict's Box action blends to 0 (clipped into the candidates'
range) and its Discrete action is candidate 0; the C, ONNX and FLL exports must do the same.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest
from deploy_models import reference_actions, relative_deviation, trained
from test_deploy_c import run_exported
from test_deploy_fuzzy import engine_outputs
from test_deploy_onnx import onnxruntime

from sb3_hfql.deploy import export_fll, export_onnx, greedy_controller
from sb3_hfql.rulebase.geometry import N_RULES


def holed(action: str):
    """The uniform FQL model with the 4 rules around one root cell removed, and states in that cell."""
    model = copy.deepcopy(trained("uniform_fql", action))
    policy = model.policy
    policy._bind()  # deepcopy copies the kernels' views apart from the buffers: share them again
    shape = tuple(int(s) for s in policy.rulebase.root_shape)  # (6, 5)
    corners = [np.ravel_multi_index((2 + a, 1 + b), shape) for a in (0, 1) for b in (0, 1)]
    policy.alive.numpy()[corners] = 0
    policy.counts.numpy()[N_RULES] -= len(corners)
    low, high = policy.obs_low.numpy(), policy.obs_high.numpy()
    step = (high - low) / (np.array(shape) - 1)
    rng = np.random.default_rng(31)
    inside = rng.uniform(low + step * [2, 1], low + step * [3, 2], size=(500, 2))
    elsewhere = rng.uniform(low, high, size=(2000, 2))
    return model, np.concatenate([inside, elsewhere]), len(inside)


@pytest.mark.parametrize("action", ["box", "discrete"])
def test_exports_act_on_an_empty_match_set_as_predict(action, tmp_path):
    model, states, n_inside = holed(action)
    expected = reference_actions(model, states)
    if model.policy.discrete:
        assert (expected[:n_inside] == 0).all()
    else:
        assert (expected[:n_inside] == 0.0).all()
    assert greedy_controller(model).match == "list"
    outputs = {
        "C": run_exported(model, states, tmp_path),
        "FLL": engine_outputs(export_fll(model, tmp_path / "holed.fll"), states),
    }
    session = onnxruntime().InferenceSession(str(export_onnx(model, tmp_path / "holed.onnx")))
    outputs["ONNX"] = session.run(None, {"observation": states})[0]
    for name, actions in outputs.items():
        if model.policy.discrete:
            chosen = (
                np.argmax(actions, axis=1)
                if name == "FLL"
                else np.asarray(actions).reshape(-1).astype(np.int64)
            )
            np.testing.assert_array_equal(chosen, expected, err_msg=name)
        else:
            assert relative_deviation(actions, expected) <= 1e-9, name
