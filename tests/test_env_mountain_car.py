"""The paper's mountain car (envs/mountain_car.py) and the shared rasteriser (envs/rendering.py)."""

from __future__ import annotations

import math

import gymnasium as gym
import numba
import numpy as np
import pytest
import sb3_hfql.envs  # noqa: F401  (registers the ids)
from sb3_hfql.envs.mountain_car import (
    POSITION_HIGH,
    POSITION_LOW,
    VELOCITY_LIMIT,
    PaperMountainCarDiscreteEnv,
    PaperMountainCarEnv,
    mountain_car_step,
)
from sb3_hfql.envs.rendering import Canvas, Viewport

ENV_IDS = ["sb3_hfql/PaperMountainCar-v0", "sb3_hfql/PaperMountainCarDiscrete-v0"]


def started(state, env_class=PaperMountainCarEnv, **kwargs):
    env = env_class(**kwargs)
    env.reset(seed=0, options={"state": state})
    return env


# --- checkers and spaces ---------------------------------------------------------------------


def test_spaces():
    env = PaperMountainCarEnv()
    assert env.observation_space.dtype == np.float64
    np.testing.assert_array_equal(env.observation_space.low, [-1.2, -0.07])
    np.testing.assert_array_equal(env.observation_space.high, [0.5, 0.07])
    assert env.action_space == gym.spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
    assert PaperMountainCarDiscreteEnv().action_space == gym.spaces.Discrete(3)
    assert (POSITION_LOW, POSITION_HIGH, VELOCITY_LIMIT) == (-1.2, 0.5, 0.07)


# --- dynamics --------------------------------------------------------------------------------


def test_ordinary_step_matches_the_formula():
    env = started((-0.5, 0.01))
    observation, reward, terminated, truncated, info = env.step(np.array([0.5], dtype=np.float32))
    velocity = 0.01 + 0.001 * 0.5 - 0.0025 * math.cos(3 * -0.5)
    assert observation[1] == pytest.approx(velocity, abs=1e-16)
    assert observation[0] == pytest.approx(-0.5 + velocity, abs=1e-16)
    assert observation.dtype == np.float64
    assert (reward, terminated, truncated, info) == (0.0, False, False, {"is_success": False})
    assert type(reward) is float and type(terminated) is bool and type(truncated) is bool


def test_wall_stops_the_car_costs_one_and_does_not_end_the_episode():
    env = started((-1.19, -0.07))
    observation, reward, terminated, truncated, info = env.step(np.array([-1.0], dtype=np.float32))
    assert observation.tolist() == [-1.2, 0.0]
    assert env.state == (-1.2, 0.0)
    assert (reward, terminated, truncated, info["is_success"]) == (-1.0, False, False, False)
    # The episode goes on from the wall.
    observation, reward, terminated, _, _ = env.step(np.array([1.0], dtype=np.float32))
    assert observation[0] > -1.2 and reward == 0.0 and not terminated


def test_goal_ends_the_episode_and_pays_for_arriving_slowly():
    env = started((0.49, 0.03))
    observation, reward, terminated, truncated, info = env.step(np.array([1.0], dtype=np.float32))
    velocity = 0.03 + 0.001 - 0.0025 * math.cos(3 * 0.49)
    assert terminated and not truncated and info["is_success"] is True
    assert reward == pytest.approx(1.0 - velocity / 0.07, abs=1e-14)
    # The true position passed the goal; the observation is clipped into the space.
    assert env.state[0] == pytest.approx(0.49 + velocity, abs=1e-16) and env.state[0] > 0.5
    assert observation[0] == 0.5 and env.observation_space.contains(observation)


def test_goal_reward_uses_the_velocity_before_any_clipping():
    position, velocity, reward, terminated = mountain_car_step(0.45, 0.07, 1.0)
    assert terminated and velocity == 0.07 and reward == pytest.approx(0.0, abs=1e-12)


def test_velocity_is_clipped_both_ways():
    _, velocity, _, _ = mountain_car_step(-0.5, 0.07, 1.0)
    assert velocity == 0.07
    _, velocity, _, _ = mountain_car_step(-0.1, -0.07, -1.0)
    assert velocity == -0.07


def test_action_is_clipped_to_plus_minus_one():
    assert mountain_car_step(-0.5, 0.0, 5.0) == mountain_car_step(-0.5, 0.0, 1.0)
    assert mountain_car_step(-0.5, 0.0, -5.0) == mountain_car_step(-0.5, 0.0, -1.0)
    env = started((-0.5, 0.0))
    observation, *_ = env.step(np.array([3.0], dtype=np.float32))
    assert tuple(observation) == mountain_car_step(-0.5, 0.0, 1.0)[:2]


def test_step_is_mountain_car_step_bit_for_bit():
    assert isinstance(mountain_car_step, numba.core.registry.CPUDispatcher)
    env = PaperMountainCarEnv()
    env.reset(seed=7)
    env.action_space.seed(7)
    position, velocity = env.state
    for _ in range(300):
        action = env.action_space.sample()
        observation, reward, terminated, _, _ = env.step(action)
        position, velocity, expected_reward, expected_terminated = mountain_car_step(
            position, velocity, float(action[0])
        )
        assert env.state == (position, velocity)
        assert reward == expected_reward and terminated == expected_terminated
        if terminated:
            break
        assert observation.tolist() == [position, velocity]


def test_a_float64_action_is_not_rounded_through_float32():
    action = 0.1234567890123456
    assert np.float64(np.float32(action)) != action
    env = started((-0.5, 0.0))
    env.step(np.array([action], dtype=np.float64))
    assert env.state == mountain_car_step(-0.5, 0.0, action)[:2]


@pytest.mark.parametrize("bad_action", [np.array([np.nan]), np.array([0.1, 0.2]), np.zeros(0)])
def test_bad_continuous_action_raises(bad_action):
    with pytest.raises(ValueError, match="one finite number"):
        started((-0.5, 0.0)).step(bad_action)


@pytest.mark.parametrize(("action", "push"), [(0, -1.0), (1, 0.0), (2, 1.0)])
def test_discrete_actions_map_to_pushes(action, push):
    env = started((-0.3, 0.01), PaperMountainCarDiscreteEnv)
    env.step(np.int64(action))
    assert env.state == mountain_car_step(-0.3, 0.01, push)[:2]


@pytest.mark.parametrize("bad_action", [3, -1, 1.0])
def test_bad_discrete_action_raises(bad_action):
    with pytest.raises(ValueError, match="must be 0"):
        started((-0.3, 0.0), PaperMountainCarDiscreteEnv).step(bad_action)


# --- reset and episodes ----------------------------------------------------------------------


def test_same_seed_same_start_states():
    first, second = PaperMountainCarEnv(), PaperMountainCarEnv()
    starts_a = [first.reset(seed=s)[0] for s in range(5)]
    starts_b = [second.reset(seed=s)[0] for s in range(5)]
    for a, b in zip(starts_a, starts_b, strict=True):
        np.testing.assert_array_equal(a, b)
    assert len({tuple(a) for a in starts_a}) == 5
    # Unseeded resets continue the seeded stream.
    np.testing.assert_array_equal(first.reset()[0], second.reset()[0])


def test_start_states_cover_the_whole_state_space():
    env = PaperMountainCarEnv()
    env.reset(seed=0)
    starts = np.array([env.reset()[0] for _ in range(400)])
    assert starts[:, 0].min() >= -1.2 and starts[:, 0].max() < 0.5
    assert starts[:, 1].min() >= -0.07 and starts[:, 1].max() <= 0.07
    assert starts[:, 0].min() < -1.0 and starts[:, 0].max() > 0.3
    assert starts[:, 1].min() < -0.05 and starts[:, 1].max() > 0.05


def test_reset_from_a_given_state():
    env = PaperMountainCarEnv()
    observation, info = env.reset(seed=1, options={"state": (-0.25, -0.03)})
    assert observation.tolist() == [-0.25, -0.03] and info == {}
    observation, _ = env.reset(options={"state": np.array([0.5, 0.07])})
    assert observation.tolist() == [0.5, 0.07]


@pytest.mark.parametrize(
    ("state", "message"),
    [
        ((-1.3, 0.0), r"position -1\.3 is outside \[-1\.2, 0\.5\]"),
        ((0.6, 0.0), r"position 0\.6 is outside"),
        ((float("nan"), 0.0), r"position nan is outside"),
        ((0.0, 0.08), r"velocity 0\.08 is outside \[-0\.07, 0\.07\]"),
        ((0.0, float("inf")), r"velocity inf is outside"),
        ((0.0, 0.0, 0.0), r"must be \(position, velocity\)"),
    ],
)
def test_reset_rejects_bad_states(state, message):
    with pytest.raises(ValueError, match=message):
        PaperMountainCarEnv().reset(options={"state": state})


def test_step_before_reset_raises():
    with pytest.raises(RuntimeError, match="reset"):
        PaperMountainCarEnv().step(np.zeros(1, dtype=np.float32))


def test_truncated_after_10000_steps_by_the_registration():
    env = gym.make("sb3_hfql/PaperMountainCarDiscrete-v0")
    assert env.spec.max_episode_steps == 10_000
    # Resting at the bottom of the valley without pushing never reaches the goal.
    env.reset(seed=0, options={"state": (-math.pi / 6, 0.0)})
    steps, terminated, truncated = 0, False, False
    while not (terminated or truncated):
        _, _, terminated, truncated, _ = env.step(1)
        steps += 1
    assert steps == 10_000 and truncated and not terminated


# --- rendering -------------------------------------------------------------------------------


def test_render_draws_a_picture_that_follows_the_car():
    env = started((-0.9, 0.0), render_mode="rgb_array")
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape == (400, 600, 3)
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) >= 5
    env.reset(options={"state": (0.3, 0.0)})
    assert not np.array_equal(env.render(), frame)


def test_render_without_render_mode_returns_none():
    env = started((-0.5, 0.0))
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None


def test_unknown_render_mode_raises():
    with pytest.raises(ValueError, match="render_mode='human'"):
        PaperMountainCarEnv(render_mode="human")


# --- the rasteriser --------------------------------------------------------------------------

WHITE, RED = (255, 255, 255), (255, 0, 0)


def is_red(image, x, y):
    return tuple(image[int(y), int(x)]) == RED


def test_canvas_starts_with_the_background_and_returns_a_copy():
    canvas = Canvas(30, 20, background=(1, 2, 3))
    image = canvas.image()
    assert image.shape == (20, 30, 3) and image.dtype == np.uint8
    assert (image == (1, 2, 3)).all()
    image[:] = 0
    assert (canvas.image() == (1, 2, 3)).all()


def test_circle_fills_inside_and_nothing_far_outside():
    canvas = Canvas(100, 80)
    canvas.circle((50.0, 40.0), 10.0, RED)
    image = canvas.image()
    assert is_red(image, 50, 40) and is_red(image, 57, 40) and is_red(image, 50, 32)
    assert not is_red(image, 50 + 9, 40 + 9)  # the bounding-box corner
    red = np.all(image == RED, axis=-1)
    rows, cols = np.nonzero(red)
    assert np.hypot(cols + 0.5 - 50, rows + 0.5 - 40).max() <= 10.0
    assert red.sum() == pytest.approx(math.pi * 100, rel=0.05)


def test_circle_outline_leaves_the_middle_empty():
    canvas = Canvas(100, 80)
    canvas.circle((50, 40), 20, RED, fill=False, width=2)
    image = canvas.image()
    assert not is_red(image, 50, 40) and is_red(image, 70, 40) and is_red(image, 50, 20)


def test_polygon_fills_a_concave_shape_but_not_its_notch():
    canvas = Canvas(40, 40)
    # A "V": the notch between the arms stays empty.
    canvas.polygon([(0, 0), (20, 30), (40, 0), (40, 40), (0, 40)], RED)
    image = canvas.image()
    assert is_red(image, 20, 35) and is_red(image, 2, 20) and is_red(image, 38, 20)
    assert not is_red(image, 20, 10)


def test_line_and_rect():
    canvas = Canvas(50, 50)
    canvas.line((0, 0), (49.9, 49.9), RED)
    image = canvas.image()
    assert all(is_red(image, i, i) for i in range(50))
    assert not is_red(image, 40, 10)
    canvas = Canvas(50, 50)
    canvas.rect((10, 10), (20, 30), RED)
    image = canvas.image()
    assert is_red(image, 15, 20) and not is_red(image, 25, 20)
    assert np.all(image == RED, axis=-1).sum() == 10 * 20
    canvas = Canvas(50, 50)
    canvas.rect((10.5, 10.5), (30.5, 30.5), RED, fill=False)
    image = canvas.image()
    assert is_red(image, 10, 20) and is_red(image, 20, 30) and not is_red(image, 20, 20)


def test_shapes_off_the_canvas_are_clipped():
    canvas = Canvas(20, 20)
    canvas.circle((-100, -100), 5, RED)
    canvas.polyline([(-10, 5), (30, 5)], RED, width=3)
    image = canvas.image()
    assert is_red(image, 0, 5) and is_red(image, 19, 5) and not is_red(image, 10, 15)


def test_viewport_flips_y_and_keeps_the_aspect():
    view = Viewport((0.0, 0.0), (2.0, 1.0), 200, 100)
    assert view.to_pixels(0.0, 0.0) == (0.0, 100.0)
    assert view.to_pixels(2.0, 1.0) == (200.0, 0.0)
    _, y_low = view.to_pixels(0.0, 0.2)
    _, y_high = view.to_pixels(0.0, 0.8)
    assert y_high < y_low  # world y up is pixel y down
    square = Viewport((0.0, 0.0), (1.0, 1.0), 200, 100, margin=10)
    assert square.scale == 80.0
    assert square.to_pixels(0.5, 0.5) == (100.0, 50.0)
    np.testing.assert_array_equal(square.points_to_pixels([(0.0, 0.0), (1.0, 1.0)]), [[60, 90], [140, 10]])
    stretched = Viewport((0.0, 0.0), (1.0, 1.0), 200, 100, keep_aspect=False)
    assert stretched.to_pixels(1.0, 1.0) == (200.0, 0.0)
