"""A hierarchical rule base (the paper's HFQL) on the paper's mountain car, grown to a rule budget.

Run: python examples/hierarchical_rule_base.py   (a few seconds)
"""

import gymnasium as gym
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

from sb3_hfql import HFQL

# variant="HFQL": triangular sets, split at the start of each episode where the expansion policy
# (the paper's variance, by default) points, until max_rules is reached. grid=3 starts from 3 x 3
# rules; q_init=1.0 is the largest reward this env pays.
model = HFQL(
    "sb3_hfql/PaperMountainCar-v0", variant="HFQL", max_rules=25, grid=3, gamma=0.98, q_init=1.0, seed=0
)
print(f"{model.n_rules} rules before training (budget {model.max_rules})")
model.learn(50_000)
print(f"{model.n_rules} rules after {model.num_timesteps:,} steps")

# A greedy test from 20 random starts, each capped at 1,000 steps: an episode ends early at the goal.
eval_env = Monitor(gym.make("sb3_hfql/PaperMountainCar-v0", max_episode_steps=1_000))
eval_env.reset(seed=0)  # the same 20 starts on every run
_, lengths = evaluate_policy(model, eval_env, n_eval_episodes=20, return_episode_rewards=True)
reached = sum(length < 1_000 for length in lengths)
print(f"reached the goal from {reached} of 20 starts, in {sum(lengths) / len(lengths):.0f} steps on average")

# Grown sets are labelled by where they sit on the initial 3 x 3 grid: LOW/MEDIUM is half-way.
print(model.rules(input_names=["position", "velocity"], action_names=["push"], sort_by="visits", top=5))
