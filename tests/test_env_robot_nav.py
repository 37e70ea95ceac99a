"""Tests of ``envs/robot_nav.py``: API conformance, dynamics, sensors, layout and solvability."""

from __future__ import annotations

import math
import re

import gymnasium as gym
import numpy as np
import pytest
import sb3_hfql.envs  # noqa: F401  (registers the ids)
from sb3_hfql.envs.robot_nav import RobotNavEnv, cast_rays, goal_seeking_action

ENV_IDS = ["sb3_hfql/RobotNav-v0", "sb3_hfql/RobotNavEmpty-v0"]
FULL_SPEED, STOP = 1.0, -1.0


def run_episode(env: gym.Env, seed: int, policy=goal_seeking_action):
    observation, _ = env.reset(seed=seed)
    episode_return, steps = 0.0, 0
    while True:
        observation, reward, terminated, truncated, info = env.step(policy(observation))
        episode_return += reward
        steps += 1
        if terminated or truncated:
            return episode_return, steps, info


def reference_ray(origin, angle, obstacles, arena_size, max_range, step=1e-3):
    """Slow, obvious reference of :func:`cast_rays`: march along the ray until something is hit."""
    distances = np.arange(0.0, max_range + step, step)
    points = np.asarray(origin) + distances[:, None] * np.array([math.cos(angle), math.sin(angle)])
    blocked = np.any((points < 0) | (points > arena_size), axis=1)
    for x, y, radius in obstacles:
        blocked |= np.hypot(points[:, 0] - x, points[:, 1] - y) <= radius
    return distances[np.argmax(blocked)] if blocked.any() else max_range


# ---------------------------------------------------------------------------- API conformance


def test_spaces_are_exact():
    env = RobotNavEnv()
    assert env.observation_space.dtype == np.float32 and env.observation_space.shape == (5,)
    np.testing.assert_array_equal(env.observation_space.low, np.float32([0, 0, 0, 0, -np.pi]))
    np.testing.assert_array_equal(env.observation_space.high, np.float32([1, 1, 1, 1, np.pi]))
    assert env.action_space.dtype == np.float32 and env.action_space.shape == (2,)
    np.testing.assert_array_equal(env.action_space.low, -1)
    np.testing.assert_array_equal(env.action_space.high, 1)


def test_seeding_is_reproducible():
    def rollout(seed):
        env = RobotNavEnv()
        env.action_space.seed(seed)
        observation, _ = env.reset(seed=seed)
        trace = [observation, env.obstacles.copy(), env.goal.copy()]
        for _ in range(50):
            observation, reward, terminated, truncated, _ = env.step(env.action_space.sample())
            trace += [observation, np.array(reward)]
            if terminated or truncated:
                observation, _ = env.reset()
                trace += [observation, env.obstacles.copy()]
        return trace

    first, second, other = rollout(7), rollout(7), rollout(8)
    assert len(first) == len(second)
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a, b)
    assert not np.array_equal(first[1], other[1])


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_observations_stay_in_space_and_types(env_id):
    env = gym.make(env_id)
    env.action_space.seed(0)
    observation, info = env.reset(seed=0)
    assert env.observation_space.contains(observation)
    for _ in range(600):
        # Mostly fast, so episodes end in collisions as well as by wandering.
        action = env.action_space.sample()
        action[0] = max(action[0], 0.0)
        observation, reward, terminated, truncated, info = env.step(action)
        assert env.observation_space.contains(observation), observation
        assert type(reward) is float and type(terminated) is bool and type(truncated) is bool
        assert type(info["is_success"]) is bool and type(info["collision"]) is bool
        assert info["is_success"] == (terminated and not info["collision"])
        if terminated or truncated:
            observation, info = env.reset()
            assert env.observation_space.contains(observation)


# ---------------------------------------------------------------------------- dynamics and reward


def test_obstacle_collision_terminates_with_penalty():
    env = RobotNavEnv()
    env.reset(
        seed=0, options={"robot_pose": (5.0, 5.0, 0.0), "goal": (1.0, 1.0), "obstacles": [(5.75, 5.0, 0.4)]}
    )
    before = env.distance_to_goal
    observation, reward, terminated, truncated, info = env.step(np.array([FULL_SPEED, 0.0], dtype=np.float32))
    assert terminated and not truncated
    assert info["collision"] and not info["is_success"]
    expected = (
        env.progress_weight * (before - env.distance_to_goal) - env.time_penalty + env.collision_penalty
    )
    assert reward == pytest.approx(expected)
    assert reward < -9.0
    assert env.observation_space.contains(observation)


def test_wall_collision_terminates():
    env = RobotNavEnv(n_obstacles=0)
    env.reset(seed=0, options={"robot_pose": (0.35, 5.0, math.pi), "goal": (8.0, 5.0)})
    observation, reward, terminated, _, info = env.step(np.array([FULL_SPEED, 0.0], dtype=np.float32))
    assert terminated and info["collision"] and reward < -9.0
    assert env.observation_space.contains(observation)


def test_reaching_the_goal_terminates_with_success():
    env = RobotNavEnv(n_obstacles=0)
    env.reset(seed=0, options={"robot_pose": (5.0, 5.0, 0.0), "goal": (5.8, 5.0)})
    forward = np.array([FULL_SPEED, 0.0], dtype=np.float32)

    _, reward, terminated, _, info = env.step(forward)  # 0.6 m left: not there yet
    assert not terminated and info["is_success"] is False
    assert reward == pytest.approx(0.2 - env.time_penalty)

    _, reward, terminated, truncated, info = env.step(forward)  # 0.4 m < goal radius
    assert terminated and not truncated
    assert info["is_success"] is True and info["collision"] is False
    assert reward == pytest.approx(0.2 - env.time_penalty + env.goal_bonus)


def test_turn_rate_and_heading_error_sign():
    env = RobotNavEnv(n_obstacles=0)
    observation, _ = env.reset(seed=0, options={"robot_pose": (5.0, 5.0, 0.0), "goal": (5.0, 8.0)})
    assert observation[4] == pytest.approx(math.pi / 2)  # goal to the left
    env.step(np.array([STOP, 1.0], dtype=np.float32))
    assert env.robot_pose[2] == pytest.approx(env.max_turn_rate * env.dt)  # positive turn is to the left
    np.testing.assert_allclose(env.robot_pose[:2], (5.0, 5.0))  # stopped: turning on the spot


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_truncation_at_registered_step_limit(env_id):
    env = gym.make(env_id)
    assert env.spec.max_episode_steps == 400
    env.reset(seed=1)
    spin_on_the_spot = np.array([STOP, 1.0], dtype=np.float32)
    for step in range(1, env.spec.max_episode_steps + 1):
        _, _, terminated, truncated, info = env.step(spin_on_the_spot)
        assert not terminated
        assert truncated == (step == env.spec.max_episode_steps)
    assert info["is_success"] is False


# ---------------------------------------------------------------------------- sensors


def test_obstacle_in_front_gives_expected_range():
    env = RobotNavEnv(sensor_range=3.0)
    observation, _ = env.reset(
        seed=0, options={"robot_pose": (5.0, 5.0, 0.0), "goal": (1.0, 9.0), "obstacles": [(6.5, 5.0, 0.5)]}
    )
    middle_ray = env.n_rays // 2
    assert env.ray_angles[middle_ray] == pytest.approx(0.0)
    assert env.ranges[middle_ray] == pytest.approx(1.0)  # 1.5 m centre to centre, less the radius
    assert observation[1] == pytest.approx(1.0 / 3.0)
    # Left and right see only walls 5 m away, beyond the sensor range.
    assert observation[0] == observation[2] == 1.0


def test_walls_seen_through_rays():
    env = RobotNavEnv(n_obstacles=0, sensor_range=10.0, n_rays=3, field_of_view=math.pi)
    observation, _ = env.reset(seed=0, options={"robot_pose": (2.0, 3.0, 0.0), "goal": (8.0, 8.0)})
    # Rays at +90, 0 and -90 degrees: top wall 7 m, right wall 8 m, bottom wall 3 m away.
    np.testing.assert_allclose(env.ranges, [7.0, 8.0, 3.0])
    np.testing.assert_allclose(observation[:3], [0.7, 0.8, 0.3], rtol=1e-6)


def test_cast_rays_matches_reference():
    rng = np.random.default_rng(0)
    obstacles = np.array([(3.0, 3.0, 0.6), (6.0, 4.0, 0.8), (4.5, 7.0, 0.5), (7.5, 7.5, 0.4)])
    for _ in range(5):
        origin = rng.uniform(0.5, 9.5, size=2)
        angles = rng.uniform(-math.pi, math.pi, size=16)
        fast = cast_rays(origin, angles, obstacles, 10.0, 4.0)
        slow = [reference_ray(origin, angle, obstacles, 10.0, 4.0) for angle in angles]
        np.testing.assert_allclose(fast, slow, atol=2e-3)


def test_cast_rays_from_inside_an_obstacle_reads_zero():
    ranges = cast_rays(np.array([3.0, 3.0]), np.array([0.0, 2.0]), np.array([(3.1, 3.0, 0.5)]), 10.0, 3.0)
    np.testing.assert_array_equal(ranges, 0.0)


# ---------------------------------------------------------------------------- layout


def test_random_layouts_keep_their_clearances():
    env = RobotNavEnv(n_obstacles=6)
    for seed in range(100):
        _, info = env.reset(seed=seed)
        assert info["n_obstacles"] == len(env.obstacles) == 6
        (x, y, _), goal, obstacles = env.robot_pose, env.goal, env.obstacles
        assert env.robot_radius < min(x, y) and max(x, y) < env.arena_size - env.robot_radius
        assert np.hypot(*(goal - (x, y))) >= env.min_goal_distance_fraction * env.arena_size
        centres, radii = obstacles[:, :2], obstacles[:, 2]
        assert np.all(np.hypot(*(centres - (x, y)).T) > radii + env.robot_radius)
        assert np.all(np.hypot(*(centres - goal).T) >= radii + env.goal_clearance)
        assert np.all(centres - radii[:, None] >= env.obstacle_gap - 1e-9)
        assert np.all(centres + radii[:, None] <= env.arena_size - env.obstacle_gap + 1e-9)
        gaps = np.hypot(*(centres[:, None] - centres[None]).transpose(2, 0, 1)) - radii[:, None] - radii[None]
        assert np.all(gaps[~np.eye(len(radii), dtype=bool)] >= env.obstacle_gap - 1e-9)


def test_crowded_arena_places_fewer_obstacles_with_a_warning():
    env = RobotNavEnv(n_obstacles=40)
    with pytest.warns(UserWarning, match="placed only"):
        _, info = env.reset(seed=0)
    assert 0 < info["n_obstacles"] < 40


# ---------------------------------------------------------------------------- arguments


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"n_obstacles": -1}, "n_obstacles=-1"),
        ({"n_obstacles": 2.5}, "n_obstacles=2.5"),
        ({"n_obstacles": 1000}, "n_obstacles=1000"),
        ({"arena_size": -10.0}, "arena_size=-10.0"),
        ({"arena_size": 1.0}, "arena_size=1.0"),
        ({"n_rays": 2}, "n_rays=2"),
        ({"sensor_range": 0.0}, "sensor_range=0.0"),
        ({"sensor_range": -1.0}, "sensor_range=-1.0"),
        ({"field_of_view": 0.0}, "field_of_view=0.0"),
        ({"field_of_view": 7.0}, "field_of_view=7.0"),
        ({"render_mode": "human"}, "render_mode='human'"),
    ],
)
def test_bad_arguments_raise(kwargs, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        RobotNavEnv(**kwargs)


def test_bad_reset_options_raise():
    env = RobotNavEnv()
    with pytest.raises(ValueError, match="robot_pose"):
        env.reset(seed=0, options={"robot_pose": (1.0, 2.0)})
    with pytest.raises(ValueError, match="start"):
        env.reset(seed=0, options={"start": (1.0, 2.0, 0.0)})


# ---------------------------------------------------------------------------- rendering


def test_render_rgb_array_is_not_blank():
    env = gym.make("sb3_hfql/RobotNav-v0", render_mode="rgb_array")
    env.reset(seed=0)
    env.step(env.action_space.sample())
    frame = env.render()
    assert isinstance(frame, np.ndarray) and frame.dtype == np.uint8
    assert frame.ndim == 3 and frame.shape[2] == 3
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) >= 5  # walls, floor, obstacles, goal, robot, rays
    assert np.any(np.all(frame == (40, 90, 200), axis=-1))  # the robot's body is visible


def test_render_without_mode_returns_none():
    env = gym.make("sb3_hfql/RobotNav-v0")
    env.reset(seed=0)
    with pytest.warns(UserWarning):
        assert env.unwrapped.render() is None


# ---------------------------------------------------------------------------- solvability


@pytest.mark.parametrize(
    ("env_id", "min_successes"), [("sb3_hfql/RobotNavEmpty-v0", 49), ("sb3_hfql/RobotNav-v0", 45)]
)
def test_scripted_controller_solves_most_episodes(env_id, min_successes):
    env = gym.make(env_id)
    results = [run_episode(env, seed) for seed in range(50)]
    successes = sum(info["is_success"] for _, _, info in results)
    assert successes >= min_successes
    successful_returns = [episode_return for episode_return, _, info in results if info["is_success"]]
    assert np.mean(successful_returns) > 10.0  # the goal bonus plus the progress made


def test_goal_seeking_action_is_a_valid_action():
    env = RobotNavEnv()
    for observation in [
        env.observation_space.low,
        env.observation_space.high,
        np.float32([0.05, 0.05, 0.05, 0.5, 0]),
    ]:
        assert env.action_space.contains(goal_seeking_action(observation))
