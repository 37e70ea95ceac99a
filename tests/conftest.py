"""Tiny deterministic environments shared by the HFQL tests."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces


class OneStepEnv(gym.Env):
    """Episodes of one step: reset at x=0.25, step to x=0.75 with reward 1.

    The episode ends by termination (``truncate=False``) or by truncation (``truncate=True``).
    With a crisp grid of 2 on [0, 1], x=0.25 is rule 0 and x=0.75 is rule 1, so the value a
    truncated episode bootstraps from is rule 1's (never updated) q.
    """

    observation_space = spaces.Box(0.0, 1.0, shape=(1,), dtype=np.float32)
    action_space = spaces.Discrete(1)

    def __init__(self, truncate: bool = False):
        self.truncate = truncate

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.array([0.25], dtype=np.float32), {}

    def step(self, action):
        return np.array([0.75], dtype=np.float32), 1.0, not self.truncate, self.truncate, {}


class BadValueEnv(gym.Env):
    """Emits ``bad`` (NaN, inf) as the observation, or as the reward, from step ``after`` on."""

    observation_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
    action_space = spaces.Discrete(2)

    def __init__(self, after: int = 5, bad: float = np.nan, in_reward: bool = False):
        self.after, self.bad, self.in_reward = after, bad, in_reward
        self.t = 0

    def _obs(self):
        value = self.bad if (self.t >= self.after and not self.in_reward) else 0.1 * (self.t % 5)
        return np.full(2, value, dtype=np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return self._obs(), {}

    def step(self, action):
        self.t += 1
        reward = self.bad if (self.in_reward and self.t >= self.after) else 0.0
        return self._obs(), float(reward), False, self.t >= 50, {}


class Point2DEnv(gym.Env):
    """A point on [-1, 1]^2 pushed by a 2-D action; reward -|position|; 20 steps an episode."""

    observation_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
    action_space = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)

    def __init__(self):
        self.pos = np.zeros(2)
        self.t = 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.pos = self.np_random.uniform(-0.8, 0.8, size=2)
        self.t = 0
        return self.pos.astype(np.float32), {}

    def step(self, action):
        self.pos = np.clip(self.pos + 0.1 * np.asarray(action, dtype=np.float64), -1.0, 1.0)
        self.t += 1
        reward = -float(np.abs(self.pos).sum())
        return self.pos.astype(np.float32), reward, False, self.t >= 20, {}


class SpacesEnv(gym.Env):
    """Any observation and action space, random samples: for the space checks."""

    def __init__(self, observation_space: spaces.Space, action_space: spaces.Space):
        self.observation_space = observation_space
        self.action_space = action_space

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return self.observation_space.sample(), {}

    def step(self, action):
        return self.observation_space.sample(), 0.0, False, False, {}


@pytest.fixture(scope="module")
def grown():
    """A hierarchical triangular model on the paper's mountain car that has split rules (30 rules,
    merged twins among them). Read-only: tests must not change it."""
    from sb3_hfql import HFQL

    model = HFQL(
        gym.make("sb3_hfql/PaperMountainCar-v0", max_episode_steps=200),
        grid=3,
        max_rules=30,
        expansion_policy="td_error",
        min_samples=5,
        seed=0,
    )
    model.learn(4000)
    assert model.n_rules > 9, "the fixture must have grown"
    return model
