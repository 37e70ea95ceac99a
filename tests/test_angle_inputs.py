"""HFQL's angle_inputs: (cos, sin) pairs read as one angle each, inside the model."""

from __future__ import annotations

import copy
import json
import warnings
import zipfile

import gymnasium as gym
import numpy as np
import pytest
from deploy_models import relative_deviation
from test_deploy_c import run_exported
from test_deploy_fuzzy import engine_outputs
from test_deploy_onnx import onnxruntime

from sb3_hfql import HFQL
from sb3_hfql.angles import ANGLE_BOUND, DETECT_STEPS, circle_pairs, off_circle, to_angles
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
    assert HFQL("Pendulum-v1", angle_inputs=None).policy.layout.n_dims == 3  # None: every input as it is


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
        (
            "Pendulum-v1",
            "yes",
            r"None, 'detect', 'auto' or a list of \(cos index, sin index\) pairs.*got 'yes'",
        ),
        ("Pendulum-v1", 1, r"None, 'detect', 'auto' or a list of \(cos index, sin index\) pairs"),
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


class CirclePairs(gym.Env):
    """Inputs 0 and 1: (cos, sin) of a random angle, off the unit circle (radius 0.5) from step
    ``leave`` of an episode on; 2 and 3: uniform in [-1, 1]; 4 and 5: (1, 0) always. All bounded to
    [-1, 1], so "auto" takes all three pairs."""

    def __init__(self, leave: int = 10**9) -> None:
        self.observation_space = gym.spaces.Box(-1.0, 1.0, (6,), np.float32)
        self.action_space = gym.spaces.Discrete(2)
        self.leave, self.t, self.steps = leave, 0, 0

    def _observation(self) -> np.ndarray:
        angle = self.np_random.uniform(-np.pi, np.pi)
        radius = 1.0 if self.t < self.leave else 0.5
        uniform = self.np_random.uniform(-1.0, 1.0, 2)
        return np.array([radius * np.cos(angle), radius * np.sin(angle), *uniform, 1.0, 0.0], np.float32)

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return self._observation(), {}

    def step(self, action):
        self.t += 1
        self.steps += 1
        return self._observation(), 0.0, False, self.t >= 100, {}


def test_the_default_reads_pairs_on_the_unit_circle_as_angles_and_learns_what_auto_learns():
    pendulum = HFQL("Pendulum-v1", seed=3)
    assert pendulum.angle_inputs == "detect" and pendulum.detected_angle_pairs == [[0, 1]]
    assert pendulum.policy.angle_pairs == ((0, 1),) and pendulum.policy.layout.n_dims == 2
    assert HFQL("Acrobot-v1").policy.angle_pairs == ((0, 1), (2, 3))
    for env_id in ("Pendulum-v1", "Acrobot-v1"):  # the rollout that looked is reseeded away
        detected = HFQL(env_id, seed=3).learn(1_500)
        auto = HFQL(env_id, seed=3, angle_inputs="auto").learn(1_500)
        np.testing.assert_array_equal(detected.policy.q.numpy(), auto.policy.q.numpy())
        np.testing.assert_array_equal(detected.policy.obs_low.numpy(), auto.policy.obs_low.numpy())


def test_detect_takes_only_pairs_on_the_circle_and_leaves_other_envs_alone():
    env = CirclePairs()
    model = HFQL(env, seed=0, q_init=100.0)  # a q_init given: the env steps for the detection alone
    # (2, 3) is off the circle, (4, 5) is on it but never moves: neither is an angle
    assert model.detected_angle_pairs == [[0, 1]] and model.policy.layout.n_dims == 5
    assert HFQL(CirclePairs(), angle_inputs="auto").policy.angle_pairs == ((0, 1), (2, 3), (4, 5))
    assert HFQL(CirclePairs(), angle_inputs=None).policy.layout.n_dims == 6
    assert env.steps == DETECT_STEPS
    cartpole = gym.make("CartPole-v1")  # no pair bounded to [-1, 1]: no rollout
    counted = CirclePairs()
    counted.observation_space = gym.spaces.Box(-2.0, 2.0, (6,), np.float32)
    assert HFQL(counted, q_init=100.0).detected_angle_pairs == [] and counted.steps == 0
    assert HFQL(cartpole).detected_angle_pairs == []
    rows = np.array([[1.0, 0.0, np.nan], [0.0, 1.0, 0.0]])
    assert off_circle(rows, ((0, 1),)) == 0.0 and off_circle(rows, ((1, 2),)) == np.inf
    assert circle_pairs(rows, ((0, 1), (1, 2))) == ((0, 1),)
    assert circle_pairs(np.array([[0.6, 0.8]] * 3), ((0, 1),)) == ()  # one angle: not seen to move


def test_a_detected_pair_that_leaves_the_circle_is_warned_about_once():
    model = HFQL(CirclePairs(leave=50), seed=0)
    assert model.detected_angle_pairs == [[0, 1]]
    with pytest.warns(
        UserWarning, match=r"left it .*angle_inputs=None to read every input as it is"
    ) as caught:
        model.learn(300)
    assert len([w for w in caught if "left it" in str(w.message)]) == 1
    explicit = HFQL(CirclePairs(leave=50), angle_inputs=[(0, 1)], seed=0)  # asked for: no warning
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        explicit.learn(300)


def test_detected_pairs_travel_with_saves_exports_and_copies_without_an_env(tmp_path):
    model = HFQL("Pendulum-v1", seed=0, q_init=0.0).learn(1_000)
    raw = raw_observations(300, seed=2)
    expected = model.predict(raw, deterministic=True)[0]
    model.save(tmp_path / "model")
    json_path, _ = model.export(tmp_path / "shared")
    document = json.loads(json_path.read_text())
    assert document["hyperparameters"]["angle_inputs"] == [[0, 1]]
    loaded = HFQL.load(tmp_path / "model")
    assert loaded.angle_inputs == "detect" and loaded.detected_angle_pairs == [[0, 1]]
    for other in (loaded, HFQL.from_export(tmp_path / "shared"), copy.deepcopy(model)):
        assert other.policy.angle_pairs == ((0, 1),)
        np.testing.assert_array_equal(other.predict(raw, deterministic=True)[0], expected)


def test_a_file_saved_before_angle_inputs_loads_with_every_input_as_it_was(tmp_path):
    """0.2 saved no angle_inputs (nor pairs found): such a model reads the raw inputs, with an env too."""
    model = HFQL("Pendulum-v1", angle_inputs=None, seed=0).learn(500)
    model.save(tmp_path / "new")
    with zipfile.ZipFile(tmp_path / "new.zip") as source, zipfile.ZipFile(tmp_path / "old.zip", "w") as old:
        for item in source.infolist():
            content = source.read(item)
            if item.filename == "data":
                data = json.loads(content)
                del data["angle_inputs"], data["detected_angle_pairs"]
                content = json.dumps(data).encode()
            old.writestr(item, content)
    raw = np.stack([gym.make("Pendulum-v1").observation_space.sample() for _ in range(100)])
    loaded = HFQL.load(tmp_path / "old", env=gym.make("Pendulum-v1"))
    assert loaded.policy.angle_pairs == () and loaded.policy.layout.n_dims == 3
    np.testing.assert_array_equal(
        loaded.predict(raw, deterministic=True)[0], model.predict(raw, deterministic=True)[0]
    )


def test_a_rule_spec_over_the_raw_inputs_says_how_to_read_them():
    spec = {"grid": 3, "rules": ["IF x0 is ZERO AND x1 is ZERO AND x2 is ZERO THEN action 2"]}
    with pytest.raises(
        ValueError, match=r"'x0' is not an input.*angle_inputs=None to name the observation's raw"
    ):
        HFQL.from_rules("Pendulum-v1", spec)
    assert HFQL.from_rules("Pendulum-v1", spec, angle_inputs=None).policy.layout.n_dims == 3


def test_policy_kwargs_cannot_set_the_angles():
    with pytest.raises(ValueError, match="HFQL's own arguments"):
        HFQL("Pendulum-v1", policy_kwargs={"angle_inputs": "auto"})
