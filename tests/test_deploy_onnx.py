"""The ONNX export: onnxruntime runs it and acts as predict does."""

from __future__ import annotations

import numpy as np
import pytest
from deploy_models import KINDS, checked_states, reference_actions, relative_deviation, trained

from sb3_hfql.deploy import DeployError, export_onnx


def onnxruntime():
    try:
        import onnxruntime
    except ImportError:
        pytest.fail("the ONNX export test needs onnxruntime: pip install 'sb3-hfql[deploy]'")
    return onnxruntime


@pytest.mark.parametrize("action", ["box", "discrete", "box2"])
@pytest.mark.parametrize("kind", KINDS)
def test_onnx_export_acts_as_predict(kind, action, tmp_path):
    model = trained(kind, action)
    states = checked_states(model, seed=3)
    path = export_onnx(model, tmp_path / "controller.onnx")
    session = onnxruntime().InferenceSession(str(path), providers=["CPUExecutionProvider"])
    (actions,) = session.run(None, {"observation": states})
    expected = reference_actions(model, states)
    predicted = model.predict(states, deterministic=True)[0]
    if model.policy.discrete:
        assert actions.dtype == np.int64 and actions.shape == predicted.shape
        np.testing.assert_array_equal(actions, predicted)
        assert len(np.unique(predicted)) > 1
    else:
        assert actions.dtype == np.float64 and actions.shape == predicted.shape
        deviation = relative_deviation(actions, expected)
        print(f"ONNX {kind} {action}: max relative deviation {deviation:.3g}")
        assert deviation <= 1e-9
        assert np.ptp(expected) > 0.1
    # one observation at a time (batch of 1) gives the same
    (single,) = session.run(None, {"observation": states[:1]})
    np.testing.assert_array_equal(single, actions[:1])


def test_onnx_export_refuses_other_suffixes(tmp_path):
    with pytest.raises(DeployError, match="ending in .onnx"):
        export_onnx(trained("uniform_fql", "box"), tmp_path / "controller.pb")
