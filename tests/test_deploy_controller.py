"""The greedy controller as plain data: its numpy replay is predict, and it says what it holds."""

from __future__ import annotations

import numpy as np
import pytest
from deploy_models import KINDS, checked_states, reference_actions, relative_deviation, trained

from sb3_hfql.deploy import greedy_controller


@pytest.mark.parametrize("action", ["box", "discrete", "box2"])
@pytest.mark.parametrize("kind", KINDS)
def test_controller_replays_predict(kind, action):
    model = trained(kind, action)
    controller = greedy_controller(model)
    states = checked_states(model, seed=21)
    expected = reference_actions(model, states)
    actions = controller.act(states)
    if controller.discrete:
        np.testing.assert_array_equal(actions, expected)
    else:
        assert relative_deviation(actions, expected) <= 1e-9
    assert len(controller.rules) == model.n_rules
    assert controller.hierarchical == model.hierarchical
    assert controller.membership == model.policy.membership
    for rule in controller.rules:
        assert rule.greedy == int(np.argmax(rule.q))
        for term, variable in zip(rule.terms, controller.inputs, strict=True):
            assert term.start < term.peak < term.end
            assert term.end > variable.low and term.start < variable.high
