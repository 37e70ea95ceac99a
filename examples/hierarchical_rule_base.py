"""A hierarchical rule base (the paper's HFQL) on the paper's mountain car, grown from 2 x 2 sets.

Run: python examples/hierarchical_rule_base.py   (about 5 seconds on a free core, plus numba's
first compile)
"""

import gymnasium as gym
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

from sb3_hfql import HFQL

# variant="HFQL": triangular sets, split at the start of each episode where the expansion policy
# (the paper's variance, by default) points, until max_rules is reached. grid=2 starts from the
# coarsest partition, 2 x 2 rules; q_init=1.0 is the largest reward this env pays.
#
# Training episodes are capped at 1,000 steps (the test's cap). Splits happen between episodes,
# and from 2 x 2 sets the car rarely reaches the goal at first, so with the env's own
# 10,000-step limit 50k steps hold a handful of episodes and growth stalls (4-17 of 20 starts
# reached). Chosen on training seeds 1-3 with benchmarks/coarse_start.py (its results:
# benchmarks/results/coarse_start*.md); checked on seeds 0, 4 and 5.
train_env = gym.make("sb3_hfql/PaperMountainCar-v0", max_episode_steps=1_000)
model = HFQL("FuzzyPolicy", train_env, variant="HFQL", max_rules=100, grid=2, gamma=0.98, q_init=1.0, seed=0)
print(f"{model.n_rules} rules before training (budget {model.max_rules})")
model.learn(100_000)
print(f"{model.n_rules} rules after {model.num_timesteps:,} steps")

# A greedy test from 20 random starts, each capped at 1,000 steps: an episode ends early at the goal.
eval_env = Monitor(gym.make("sb3_hfql/PaperMountainCar-v0", max_episode_steps=1_000))
eval_env.reset(seed=0)  # the same 20 starts on every run
_, lengths = evaluate_policy(model, eval_env, n_eval_episodes=20, return_episode_rewards=True)
reached = sum(length < 1_000 for length in lengths)
print(f"reached the goal from {reached} of 20 starts, in {sum(lengths) / len(lengths):.0f} steps on average")

# Grown sets are labelled from the initial 2 x 2 sets (NEGATIVE/POSITIVE: half-way; LOW+: just
# above LOW) or, deeper down, by their centre (≈ -0.562).
print(model.rules(input_names=["position", "velocity"], action_names=["push"], sort_by="visits", top=5))
