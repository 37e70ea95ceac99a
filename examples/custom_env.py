"""HFQL on a Gymnasium environment of your own, whose observation space is partly unbounded.

Run: python examples/custom_env.py   (a few seconds)
"""

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.wrappers import TimeLimit
from stable_baselines3.common.env_checker import check_env
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

from sb3_hfql import HFQL


class PointToCentre(gym.Env):
    """A point on the line [-1, 1] is pushed by the action and must reach the centre and stay there.

    Observation: (position in [-1, 1], velocity, unbounded in the space). Action: the push, in [-1, 1].
    Reward: -|position| per step. Friction keeps the velocity within +/- 0.2.
    """

    def __init__(self):
        self.observation_space = spaces.Box(
            low=np.array([-1.0, -np.inf], dtype=np.float32), high=np.array([1.0, np.inf], dtype=np.float32)
        )
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.position, self.velocity = float(self.np_random.uniform(-1.0, 1.0)), 0.0
        return self._observation(), {}

    def step(self, action):
        push = float(np.clip(action[0], -1.0, 1.0))
        self.velocity = 0.9 * self.velocity + 0.02 * push
        self.position = float(np.clip(self.position + self.velocity, -1.0, 1.0))
        return self._observation(), -abs(self.position), False, False, {}

    def _observation(self):
        return np.array([self.position, self.velocity], dtype=np.float32)


def make_env():
    return Monitor(TimeLimit(PointToCentre(), max_episode_steps=100))


check_env(PointToCentre())  # SB3's checks: dtypes, spaces, reset and step signatures

# HFQL partitions the observation's bounds. By default it measures an input the space leaves
# unbounded from a warm-up of random actions; where you know the range, pass observation_bounds.
measured = HFQL(make_env(), seed=0)
low, high = measured.measured_observation_bounds
print(f"velocity range measured by a random warm-up: [{low[1]:.3f}, {high[1]:.3f}]")

# Every reward is <= 0, so q_init=0 is already optimistic (the default 100 suits MountainCarContinuous).
bounds = ([-1.0, -0.2], [1.0, 0.2])
model = HFQL(make_env(), observation_bounds=bounds, grid=7, gamma=0.95, q_init=0.0, seed=0)
eval_env = make_env()
eval_env.reset(seed=0)  # the same evaluation episodes on every run
untrained, _ = evaluate_policy(model, eval_env, n_eval_episodes=20)
model.learn(20_000)
trained, _ = evaluate_policy(model, eval_env, n_eval_episodes=20)
print(f"mean reward over 20 episodes: {untrained:.1f} untrained, {trained:.1f} after 20,000 steps")
print(model.rules(input_names=["position", "velocity"], action_names=["push"], sort_by="visits", top=3))
