"""HFQL's angle_inputs: (cos, sin) pairs read as one angle each, inside the model."""

from __future__ import annotations

import copy

import gymnasium as gym
import numpy as np
import pytest
from deploy_models import relative_deviation
from test_deploy_c import run_exported
from test_deploy_fuzzy import engine_outputs
from test_deploy_onnx import onnxruntime

from sb3_hfql import HFQL
from sb3_hfql.angles import ANGLE_BOUND, to_angles
from sb3_hfql.deploy import export_fll, export_onnx, greedy_controller
from sb3_hfql.wrappers import AngleObservation


def raw_observations(n: int, seed: int = 0) -> np.ndarray:
    """Pendulum observations (cos, sin, velocity) over the whole circle and velocity range."""
    rng = np.random.default_rng(seed)
    theta = rng.uniform(-np.pi, np.pi, n)
    return np.stack([np.cos(theta), np.sin(theta), rng.uniform(-8.0, 8.0, n)], axis=1).astype(np.float32)


@pytest.fixture(scope="module")
def pendulum():
    return HFQL("Pendulum-v1", angle_inputs="auto", seed=0, q_init=0.0).learn(3_000)


@pytest.mark.parametrize(
    "env_id, angle_inputs",
    [("Pendulum-v1", [(0, 1)]), ("Acrobot-v1", "auto")],
)
def test_the_option_learns_what_the_wrapper_learns_bit_for_bit(env_id, angle_inputs):
    inside = HFQL(env_id, angle_inputs=angle_inputs, seed=3).learn(2_000)
    wrapped = HFQL(AngleObservation(gym.make(env_id)), seed=3).learn(2_000)
    assert inside.policy.layout == wrapped.policy.layout
    np.testing.assert_array_equal(inside.policy.obs_low.numpy(), wrapped.policy.obs_low.numpy())
    np.testing.assert_array_equal(inside.policy.q.numpy(), wrapped.policy.q.numpy())
    raw = np.stack([gym.make(env_id).observation_space.sample() for _ in range(200)])
    angles = np.stack([AngleObservation(gym.make(env_id)).observation(row) for row in raw])
    np.testing.assert_array_equal(to_angles(raw.astype(np.float64), inside.policy.angle_pairs), angles)
    np.testing.assert_array_equal(
        inside.predict(raw, deterministic=True)[0], wrapped.predict(angles, deterministic=True)[0]
    )


def test_auto_finds_the_pairs_and_the_defaults_follow_the_input_count():
    acrobot = HFQL("Acrobot-v1", angle_inputs="auto", seed=0)
    assert acrobot.policy.angle_pairs == ((0, 1), (2, 3)) and acrobot.policy.layout.n_dims == 4
    assert acrobot.max_rules == 500 * 4  # the scaled default of 4 inputs, not 6
    low, high = acrobot.policy.obs_low.numpy(), acrobot.policy.obs_high.numpy()
    np.testing.assert_array_equal(low[:2], [-ANGLE_BOUND, -ANGLE_BOUND])
    np.testing.assert_array_equal(
        high[2:], gym.make("Acrobot-v1").observation_space.high[4:].astype(np.float64)
    )
    pendulum = HFQL("Pendulum-v1", angle_inputs="auto")
    assert (
        pendulum.policy.layout.n_dims == 2 and not pendulum.hierarchical
    )  # two inputs: the default uniform grid
    assert HFQL("Pendulum-v1").policy.layout.n_dims == 3  # off by default


def test_rules_and_exports_name_the_angle(pendulum, tmp_path):
    names = greedy_controller(pendulum).inputs
    assert [v.name for v in names] == ["atan2_x1_x0", "x2"]
    assert names[0].low == -ANGLE_BOUND and names[1].high == 8.0
    assert pendulum.rules()[0].sets[0].input == "atan2_x1_x0"
    assert str(pendulum.rules()[0]).startswith("IF atan2_x1_x0 is ")
    spec = {"grid": 3, "rules": ["IF atan2_x1_x0 is ZERO AND x2 is ZERO THEN action 2"]}
    written = HFQL.from_rules("Pendulum-v1", spec, angle_inputs="auto")
    assert str(written.rules()[4]).startswith("IF atan2_x1_x0 is ZERO AND x2 is ZERO THEN action 2 ")


def test_exports_act_on_the_angles_as_predict_on_the_observations(pendulum, tmp_path):
    raw = raw_observations(5_000)
    angles = to_angles(raw.astype(np.float64), pendulum.policy.angle_pairs)
    predicted = pendulum.predict(raw, deterministic=True)[0].astype(np.float64)
    clipped = np.clip(pendulum.policy.act(raw, 0.0), -2.0, 2.0)
    assert np.ptp(clipped) > 0.1, "a constant policy would not test the blend"
    assert relative_deviation(greedy_controller(pendulum).act(angles), clipped) <= 1e-12
    assert relative_deviation(run_exported(pendulum, angles, tmp_path), clipped) <= 1e-9
    session = onnxruntime().InferenceSession(
        str(export_onnx(pendulum, tmp_path / "c.onnx")), providers=["CPUExecutionProvider"]
    )
    assert relative_deviation(session.run(None, {"observation": angles})[0], clipped) <= 1e-9
    assert (
        relative_deviation(engine_outputs(str(export_fll(pendulum, tmp_path / "c.fll")), angles), clipped)
        <= 1e-9
    )
    np.testing.assert_array_equal(clipped.astype(np.float32), predicted.astype(np.float32))


def test_save_load_export_and_copies_keep_the_angles(pendulum, tmp_path):
    raw = raw_observations(500, seed=1)
    expected = pendulum.predict(raw, deterministic=True)[0]
    pendulum.save(tmp_path / "model")
    pendulum.export(tmp_path / "shared")
    for other in (
        HFQL.load(tmp_path / "model"),
        HFQL.from_export(tmp_path / "shared"),
        copy.deepcopy(pendulum),
    ):
        assert other.angle_inputs == "auto" and other.policy.angle_pairs == ((0, 1),)
        np.testing.assert_array_equal(other.predict(raw, deterministic=True)[0], expected)
    explicit = HFQL("Pendulum-v1", angle_inputs=[[0, 1]])
    explicit.export(tmp_path / "explicit")
    assert HFQL.from_export(tmp_path / "explicit").angle_inputs == ((0, 1),)


@pytest.mark.parametrize(
    "env_id, angle_inputs, message",
    [
        ("Pendulum-v1", "yes", r"None, 'auto' or a list of \(cos index, sin index\) pairs.*got 'yes'"),
        ("Pendulum-v1", 1, r"None, 'auto' or a list of \(cos index, sin index\) pairs"),
        ("Pendulum-v1", [(0, 0)], "distinct"),
        ("Pendulum-v1", [(0, 5)], r"the inputs 0\.\.2"),
        ("Pendulum-v1", [(0, 1.5)], "distinct"),
        ("Pendulum-v1", [(True, 1)], "distinct"),
        ("Pendulum-v1", [("0", "1")], "distinct"),
        ("Pendulum-v1", [], "distinct"),
        ("MountainCar-v0", "auto", r"found no pair of adjacent inputs bounded to \[-1, 1\]"),
        ("FrozenLake-v1", [(0, 1)], "applies to a 1-D Box observation space"),
    ],
)
def test_bad_angle_inputs_name_the_fix(env_id, angle_inputs, message):
    with pytest.raises(ValueError, match=message):
        HFQL(env_id, angle_inputs=angle_inputs)


def test_policy_kwargs_cannot_set_the_angles():
    with pytest.raises(ValueError, match="HFQL's own arguments"):
        HFQL("Pendulum-v1", policy_kwargs={"angle_inputs": "auto"})
