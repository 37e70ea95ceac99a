"""Gymnasium's and SB3's env checkers on every environment the package registers, warnings as errors."""

from __future__ import annotations

import warnings

import gymnasium as gym
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from sb3_hfql.envs import ENV_IDS
from stable_baselines3.common.env_checker import check_env as sb3_check_env

HIGHWAY_IDS = {"sb3_hfql/LaneKeeping-v0", "sb3_hfql/Racetrack-v0"}


def make(env_id: str, **kwargs) -> gym.Env:
    if env_id in HIGHWAY_IDS:
        pytest.importorskip("highway_env")
    return gym.make(env_id, **kwargs)


def test_every_registered_env_is_checked():
    assert set(ENV_IDS) >= HIGHWAY_IDS and len(ENV_IDS) == 6


@pytest.mark.parametrize("render_mode", [None, "rgb_array"])
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_gymnasium_checker_passes_without_warnings(env_id, render_mode):
    env = make(env_id, render_mode=render_mode)
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)
        gym_check_env(env.unwrapped, skip_render_check=render_mode is None)
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_sb3_checker_passes_without_warnings(env_id):
    env = make(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)
        sb3_check_env(env.unwrapped, warn=True)
    env.close()
