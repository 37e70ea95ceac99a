"""The box a rule base partitions when the observation space does not give a usable one.

``observation_bounds="auto"`` (and the default, for inputs the space leaves unbounded) measures
each input's range from a short warm-up rollout of random actions, widened by a margin; when
the env is a :class:`~stable_baselines3.common.vec_env.VecNormalize` that normalises
observations, ``"auto"`` takes ``[-clip_obs, clip_obs]`` instead (the space keeps the raw
bounds, but the observations HFQL sees are normalised and clipped there).

These choices are ours, not the paper's (its mountain car has fixed bounds).
"""

from __future__ import annotations

import math

import numpy as np
from stable_baselines3.common.vec_env import VecEnv, unwrap_vec_normalize

WARMUP_STEPS = 2_000  # env steps (summed over the VecEnv's envs) of the warm-up rollout
MARGIN = 0.1  # measured ranges are widened by this share of their span on each side


def normalised_bounds(env: VecEnv | None) -> tuple[np.ndarray, np.ndarray] | None:
    """``(-clip_obs, clip_obs)`` per input when ``env`` is (or wraps) a VecNormalize of observations."""
    if env is None:
        return None
    normaliser = unwrap_vec_normalize(env)
    if normaliser is None or not normaliser.norm_obs:
        return None
    shape = env.observation_space.shape
    assert shape is not None
    clip = float(normaliser.clip_obs)
    return np.full(shape, -clip), np.full(shape, clip)


def measure_bounds(
    env: VecEnv, steps: int = WARMUP_STEPS, margin: float = MARGIN
) -> tuple[np.ndarray, np.ndarray]:
    """Each input's range over ``steps`` env steps of uniformly random actions, widened by ``margin``.

    The rollout starts with ``env.reset()`` and counts the true last observation of every episode
    that ends. An input that never moved gets a range of 1 on either side of its value.
    """
    observations = [np.asarray(env.reset(), dtype=np.float64)]
    for _ in range(max(math.ceil(steps / env.num_envs), 1)):
        actions = np.array([env.action_space.sample() for _ in range(env.num_envs)])
        obs, _, dones, infos = env.step(actions)
        observations.append(np.asarray(obs, dtype=np.float64))
        for idx in np.flatnonzero(dones):
            observations.append(np.asarray(infos[idx]["terminal_observation"], dtype=np.float64)[None])
    seen = np.concatenate(observations).reshape(-1, env.observation_space.shape[0])  # type: ignore[index]
    seen = seen[np.isfinite(seen).all(axis=1)]
    if seen.shape[0] == 0:
        raise ValueError(
            "observation_bounds could not be measured: every observation of the warm-up rollout was "
            "NaN or infinite; fix the environment or pass observation_bounds=(low, high)"
        )
    low, high = seen.min(axis=0), seen.max(axis=0)
    span = high - low
    widen = np.where(span > 0, margin * span, 1.0)
    return low - widen, high + widen


__all__ = ["MARGIN", "WARMUP_STEPS", "measure_bounds", "normalised_bounds"]
