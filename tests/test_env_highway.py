"""Low-dimensional views of highway-env's lane-keeping and racetrack tasks (envs/highway.py).

All tests but the two about the optional dependency need highway-env (the ``highway`` extra)
and are skipped without it.
"""

from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import sb3_hfql.envs  # noqa: F401  (registers the ids)
from gymnasium.error import DependencyNotInstalled
from sb3_hfql.envs.highway import INSTALL_HINT, LaneKeepingEnv, RacetrackEnv, proportional_steering

ENV_IDS = ["sb3_hfql/LaneKeeping-v0", "sb3_hfql/Racetrack-v0"]
ROOT = Path(__file__).resolve().parents[1]


def needs_highway_env():
    return pytest.importorskip("highway_env")


def rollout(env, policy, seed):
    """Run one episode; return the observations (including the first), rewards and last info."""
    obs, _ = env.reset(seed=seed)
    observations, rewards = [obs], []
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        observations.append(obs)
        rewards.append(reward)
        if terminated or truncated:
            return np.array(observations), np.array(rewards), terminated, truncated, info


# --- the optional dependency (these always run) ------------------------------------------------


@pytest.mark.parametrize("env_class", [LaneKeepingEnv, RacetrackEnv])
def test_missing_extra_says_how_to_install(monkeypatch, env_class):
    monkeypatch.setitem(sys.modules, "highway_env", None)  # makes `import highway_env` fail
    with pytest.raises(ImportError, match=r'pip install "sb3-hfql\[highway\]"') as excinfo:
        env_class()
    assert isinstance(excinfo.value, DependencyNotInstalled)
    assert INSTALL_HINT == 'pip install "sb3-hfql[highway]"'
    with pytest.raises(DependencyNotInstalled, match="highway-env"):
        gym.make("sb3_hfql/LaneKeeping-v0")


def test_importing_the_module_does_not_import_highway_env():
    code = "import sys, sb3_hfql.envs.highway; assert 'highway_env' not in sys.modules, 'imported eagerly'"
    subprocess.run([sys.executable, "-c", code], cwd=ROOT, check=True)


# --- checkers and spaces -----------------------------------------------------------------------


@pytest.mark.parametrize(
    "make_env",
    [lambda: RacetrackEnv(lateral_rate=True, lookahead=5.0)],
    ids=["racetrack-4d"],
)
def test_sb3_checker_passes_on_the_four_input_racetrack(make_env):
    # The registered ids are checked in test_env_checkers.py.
    needs_highway_env()
    from stable_baselines3.common.env_checker import check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)
        check_env(make_env(), warn=True)


def test_spaces():
    needs_highway_env()
    action_space = gym.spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
    lane_keeping = LaneKeepingEnv()
    assert lane_keeping.action_space == action_space
    assert lane_keeping.observation_space.dtype == np.float32
    np.testing.assert_array_equal(lane_keeping.observation_space.high, [5.0, 1.0, 5.0, 2.0])
    np.testing.assert_array_equal(lane_keeping.observation_space.low, [-5.0, -1.0, -5.0, -2.0])
    highs = {
        (False, None): ([2.5, 1.0]),
        (True, None): ([2.5, 1.0, 5.0]),
        (False, 5.0): ([2.5, 1.0, 1.5]),
        (True, 5.0): ([2.5, 1.0, 5.0, 1.5]),
    }
    for (lateral_rate, lookahead), high in highs.items():
        racetrack = RacetrackEnv(lateral_rate=lateral_rate, lookahead=lookahead)
        assert racetrack.action_space == action_space
        assert racetrack.observation_space.dtype == np.float32
        np.testing.assert_array_equal(racetrack.observation_space.high, high)
        np.testing.assert_array_equal(racetrack.observation_space.low, -np.array(high))
        obs, _ = racetrack.reset(seed=0)
        assert obs.shape == (len(high),) and obs.dtype == np.float32


def test_bad_arguments():
    needs_highway_env()
    with pytest.raises(ValueError, match="render_mode"):
        LaneKeepingEnv(render_mode="human")
    with pytest.raises(ValueError, match="max_episode_steps"):
        RacetrackEnv(max_episode_steps=0)
    with pytest.raises(ValueError, match="lookahead"):
        RacetrackEnv(lookahead=-1.0)


# --- observations ------------------------------------------------------------------------------


def test_lane_keeping_observation_is_not_stale_unlike_the_raw_one():
    needs_highway_env()
    from highway_env.envs.lane_keeping_env import LaneKeepingEnv as RawLaneKeepingEnv

    strong_left = np.array([1.0], dtype=np.float32)

    # highway-env's own observation lags by one step: after the first step it still shows
    # the heading from before that step, and the second step shows the first step's heading.
    raw = RawLaneKeepingEnv({"state_noise": 0.0, "derivative_noise": 0.0})
    raw_obs, _ = raw.reset(seed=0)
    heading_0 = raw.vehicle.heading
    assert raw_obs["state"][1, 0] == pytest.approx(heading_0)
    raw_obs, *_ = raw.step(strong_left)
    heading_1 = raw.vehicle.heading
    assert heading_1 - heading_0 > 0.05  # the vehicle did turn in this step ...
    assert raw_obs["state"][1, 0] == pytest.approx(heading_0)  # ... the raw observation did not
    raw_obs, *_ = raw.step(strong_left)
    assert raw_obs["state"][1, 0] == pytest.approx(heading_1)

    # Ours shows the turn in the same step, and matches the vehicle and lane right now.
    env = LaneKeepingEnv(randomize_start=False)
    obs, _ = env.reset(seed=0)
    assert obs[0] == pytest.approx(-4.0, abs=1e-5) and obs[1] == pytest.approx(0.0, abs=1e-6)
    for _ in range(2):
        previous = obs
        obs, *_ = env.step(strong_left)
        assert obs[1] - previous[1] > 0.05  # heading error grows with left steering at once
        assert obs[3] > 0.5  # and so does its rate
        vehicle, lane = env.inner_env.vehicle, env.lane
        longitudinal, lateral = lane.local_coordinates(vehicle.position)
        heading_error = (vehicle.heading - lane.heading_at(longitudinal) + np.pi) % (2 * np.pi) - np.pi
        assert obs[0] == pytest.approx(lateral, abs=1e-5)
        assert obs[1] == pytest.approx(heading_error, abs=1e-6)


def test_lane_keeping_rates_match_finite_differences():
    needs_highway_env()
    env = LaneKeepingEnv()
    observations, *_ = rollout(env, proportional_steering, seed=3)
    dt = 1.0 / env.inner_env.config["policy_frequency"]
    central = (observations[2:, :2] - observations[:-2, :2]) / (2 * dt)
    np.testing.assert_allclose(observations[1:-1, 2:], central, atol=0.3)
    assert np.abs(observations[:, 2]).max() > 1.0  # the rates are not trivially ~0


def test_racetrack_lateral_rate_and_lookahead():
    needs_highway_env()
    env = RacetrackEnv(lateral_rate=True, lookahead=5.0)
    observations, *_ = rollout(env, proportional_steering, seed=1)
    dt = 1.0 / env.inner_env.config["policy_frequency"]
    central = (observations[2:, 0] - observations[:-2, 0]) / (2 * dt)
    jumps = np.abs(np.diff(observations[:, 0])) > 1.0  # lane changes make the offset jump
    smooth = ~(jumps[1:] | jumps[:-1])
    assert np.median(np.abs(observations[1:-1, 2] - central)[smooth]) < 0.2

    # The look-ahead follows the road network into the next lane: 1 m before the end of the
    # first straight, 5 m ahead is 4 m into the first curve.
    env.reset(seed=0)
    network = env.inner_env.road.network
    straight = network.get_lane(("a", "b", 0))
    curve = network.get_lane(("b", "c", 0))
    ahead = env._lookahead_heading(("a", "b", 0), straight, straight.length - 1.0)
    assert ahead == pytest.approx(curve.heading_at(4.0))
    assert abs(ahead - straight.heading_at(0.0)) > 0.1
    assert env._lookahead_heading(("a", "b", 0), straight, 10.0) == pytest.approx(straight.heading_at(15.0))


@pytest.mark.parametrize("env_class", [LaneKeepingEnv, RacetrackEnv])
def test_observations_stay_in_the_space_and_types_are_python(env_class):
    needs_highway_env()
    env = env_class()
    for seed, policy in [(0, lambda obs: env.action_space.sample()), (1, proportional_steering)]:
        env.action_space.seed(seed)
        obs, _ = env.reset(seed=seed)
        assert env.observation_space.contains(obs)
        for _ in range(env.max_episode_steps):
            obs, reward, terminated, truncated, info = env.step(policy(obs))
            assert obs.dtype == np.float32 and env.observation_space.contains(obs)
            assert type(reward) is float and type(terminated) is bool and type(truncated) is bool
            if terminated or truncated:
                break
        assert isinstance(info["is_success"], bool)


# --- seeding, episodes, reward, rendering ------------------------------------------------------


@pytest.mark.parametrize("env_class", [LaneKeepingEnv, RacetrackEnv])
def test_same_seed_same_trajectory(env_class):
    needs_highway_env()
    actions = np.random.default_rng(0).uniform(-0.3, 0.3, size=(40, 1)).astype(np.float32)

    def trajectory(seed):
        env = env_class()
        obs, _ = env.reset(seed=seed)
        start = tuple(env.inner_env.vehicle.position)
        observations, rewards = [obs], []
        for action in actions:
            obs, reward, terminated, truncated, _ = env.step(action)
            observations.append(obs)
            rewards.append(reward)
            if terminated or truncated:
                break
        return np.array(observations), rewards, start

    first, second = trajectory(7), trajectory(7)
    np.testing.assert_array_equal(first[0], second[0])
    assert first[1] == second[1] and first[2] == second[2]
    assert len({trajectory(seed)[2] for seed in range(4)}) > 1  # the seed matters


def test_lane_keeping_episode_end_and_reward():
    needs_highway_env()
    env = LaneKeepingEnv(max_episode_steps=20)
    observations, rewards, terminated, truncated, info = rollout(env, proportional_steering, seed=0)
    assert (len(rewards), terminated, truncated, info["is_success"]) == (20, False, True, True)
    # The inner reward, 1 - (lateral error / lane width)^2, with the lateral error we observe.
    np.testing.assert_allclose(rewards, 1.0 - (observations[1:, 0] / 10.0) ** 2, atol=1e-5)

    env = LaneKeepingEnv()
    hard_right = lambda obs: np.array([-1.0], dtype=np.float32)  # noqa: E731
    observations, rewards, terminated, truncated, info = rollout(env, hard_right, seed=0)
    assert terminated and not truncated and info["is_success"] is False
    assert len(rewards) < 50 and abs(info["lateral_error"]) > 5.0
    assert observations[-1, 0] == -5.0  # clipped into the space


def test_racetrack_episode_end():
    needs_highway_env()
    env = RacetrackEnv(max_episode_steps=20)
    _, rewards, terminated, truncated, info = rollout(env, proportional_steering, seed=0)
    assert (len(rewards), terminated, truncated, info["is_success"]) == (20, False, True, True)

    env = RacetrackEnv()
    hard_left = lambda obs: np.array([1.0], dtype=np.float32)  # noqa: E731
    _, rewards, terminated, truncated, info = rollout(env, hard_left, seed=0)
    assert terminated and not truncated and info["is_success"] is False and not info["on_road"]
    assert rewards[-1] == 0.0  # the inner reward is 0 off-road


@pytest.mark.parametrize(("env_id", "minimum"), [(ENV_IDS[0], 299.0), (ENV_IDS[1], 285.0)])
def test_proportional_controller_solves_the_task(env_id, minimum):
    needs_highway_env()
    env = gym.make(env_id)
    for seed in range(2):
        _, rewards, terminated, truncated, info = rollout(env, proportional_steering, seed=seed)
        assert truncated and not terminated and info["is_success"]
        assert len(rewards) == 300 and minimum < rewards.sum() <= 300.0


@pytest.mark.parametrize("env_class", [LaneKeepingEnv, RacetrackEnv])
def test_rgb_array_render(env_class):
    needs_highway_env()
    env = env_class(render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    config = env.inner_env.config
    assert first.shape == (config["screen_height"], config["screen_width"], 3)
    assert first.dtype == np.uint8
    assert first.std() > 1.0  # not a blank (black) frame
    for _ in range(5):
        env.step(np.array([0.5], dtype=np.float32))
    assert (env.render() != first).any()
    env.close()
    env.close()
    with pytest.warns(UserWarning, match="render_mode"):
        assert env_class().render() is None
