"""Small trained models the deploy tests export (built once per test session, in seconds)."""

from __future__ import annotations

import functools

import gymnasium as gym
import numpy as np

from sb3_hfql import HFQL


class Reach(gym.Env):
    """3 inputs, a 2-D Box action with unequal bounds: act (s0, s1 * s2 / 2) for a random state s."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (3,), dtype=np.float32)
    action_space = gym.spaces.Box(np.array([-1.0, -0.5], np.float32), np.array([1.0, 0.5], np.float32))

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.steps = 0
        self.state = self.np_random.uniform(-1.0, 1.0, 3).astype(np.float32)
        return self.state, {}

    def step(self, action):
        target = np.array([self.state[0], self.state[1] * self.state[2] / 2])
        reward = float(-np.sum((np.asarray(action, dtype=np.float64) - target) ** 2))
        self.steps += 1
        self.state = self.np_random.uniform(-1.0, 1.0, 3).astype(np.float32)
        return self.state, reward, False, self.steps >= 50, {}


# action kind -> env: Box (1-D action), Discrete, and Box with 3 inputs and a 2-D action
ENVS = {"box": "MountainCarContinuous-v0", "discrete": "sb3_hfql/PaperMountainCarDiscrete-v0", "box2": Reach}
KINDS = ("uniform_fql", "grown_hfql", "crisp_hql", "tiled_fql", "tiled_ql")


@functools.cache
def trained(kind: str, action: str) -> HFQL:
    """A tiny model of ``kind`` (uniform FQL, grown HFQL, crisp HQL, or FQL / QL over 3 tilings of a
    uniform grid) on the ``action`` env."""
    env = ENVS[action]
    if not isinstance(env, str):
        env = env()
    common: dict = dict(seed=0, q_init=1.0, exploration_initial_eps=0.3, exploration_final_eps=0.1)
    # grown from 3 x 3 to the budget within the run: split at steps, on the TD-error evidence
    growth: dict = dict(
        grid=3,
        max_rules=60 if action != "box2" else 80,
        split_timing="step",
        min_samples=2,
        expansion_policy="td_error",
    )
    settings = {
        "uniform_fql": dict(membership="triangular", grid=(6, 5) if action != "box2" else 4, max_rules=None),
        "grown_hfql": dict(membership="triangular", **growth),
        "crisp_hql": dict(membership="crisp", **growth),
        "tiled_fql": dict(membership="triangular", grid=4, max_rules=None, tilings=3),
        "tiled_ql": dict(membership="crisp", grid=4, max_rules=None, tilings=3),
    }
    model = HFQL(env, **settings[kind], **common)
    model.learn(3000)
    if model.hierarchical:
        assert model.policy.layout.n_roots < model.n_rules, f"{kind} on {env} did not grow"
    return model


def random_states(model: HFQL, n: int = 10_000, seed: int = 0, outside: float = 0.0) -> np.ndarray:
    """n uniform states in the rule base's bounds, widened by ``outside`` of the span on each side."""
    low = model.policy.obs_low.numpy()
    high = model.policy.obs_high.numpy()
    span = high - low
    rng = np.random.default_rng(seed)
    return rng.uniform(low - outside * span, high + outside * span, size=(n, low.shape[0]))


def checked_states(model: HFQL, seed: int, outside: bool = True) -> np.ndarray:
    """10,000 random states in the bounds, then (if ``outside``) 1,000 beyond them that predict clips."""
    states = random_states(model, 10_000, seed=seed)
    if not outside:
        return states
    return np.concatenate([states, random_states(model, 1_000, seed=seed + 1000, outside=0.2)])


def reference_actions(model: HFQL, states: np.ndarray) -> np.ndarray:
    """predict(deterministic=True) before its cast to the Box's dtype: float64 Box actions
    (clipped to the space as predict clips) or int64 Discrete indices."""
    actions = model.policy.act(states, 0.0)
    if model.policy.discrete:
        return actions
    space = model.action_space
    return np.clip(actions, space.low.astype(np.float64), space.high.astype(np.float64))


def relative_deviation(actual: np.ndarray, expected: np.ndarray) -> float:
    """max |actual - expected| / max(|expected|, 1): relative, and absolute near 0."""
    actual = np.asarray(actual, dtype=np.float64).reshape(expected.shape)
    return float(np.max(np.abs(actual - expected) / np.maximum(np.abs(expected), 1.0)))
