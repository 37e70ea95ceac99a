"""sb3_hfql.wrappers: AngleObservation turns (cos, sin) pairs into angles."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from conftest import SpacesEnv
from gymnasium import spaces
from stable_baselines3.common.env_checker import check_env

from sb3_hfql import HFQL
from sb3_hfql.wrappers import AngleObservation


def test_pendulum_angle_and_velocity():
    env = AngleObservation(gym.make("Pendulum-v1"))
    assert env.pairs == [(0, 1)] and env.observation_space.shape == (2,)
    np.testing.assert_allclose(env.observation_space.low, [-np.pi, -8.0], rtol=1e-6)
    raw = gym.make("Pendulum-v1")
    obs, _ = env.reset(seed=3)
    cos_sin, _ = raw.reset(seed=3)
    assert obs[0] == pytest.approx(np.arctan2(cos_sin[1], cos_sin[0]), abs=1e-6)
    assert obs[1] == pytest.approx(cos_sin[2], abs=1e-6)
    check_env(env)


def test_acrobot_two_angles_keep_the_velocities():
    env = AngleObservation(gym.make("Acrobot-v1"))
    assert env.pairs == [(0, 1), (2, 3)] and env.observation_space.shape == (4,)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    HFQL(env, grid=3, seed=0).learn(300)


@pytest.mark.parametrize(
    "pairs, message",
    [
        ([(0, 0)], "distinct"),
        ([(0, 5)], r"inputs 0\.\.2"),
        ([(0,)], "distinct"),
    ],
)
def test_bad_pairs_name_the_fix(pairs, message):
    with pytest.raises(ValueError, match=message):
        AngleObservation(gym.make("Pendulum-v1"), pairs=pairs)


def test_spaces_without_unit_pairs_are_refused():
    with pytest.raises(ValueError, match=r"no \(cos, sin\) pair"):
        AngleObservation(gym.make("MountainCar-v0"))
    with pytest.raises(ValueError, match="1-D Box"):
        AngleObservation(SpacesEnv(spaces.Discrete(3), spaces.Discrete(2)))
