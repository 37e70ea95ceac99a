"""Train HFQL on MountainCarContinuous-v0, evaluate it, save it and load it back.

Run: python examples/train_and_evaluate.py   (a few seconds on one CPU core)
Writes: runs/examples/train_and_evaluate/hfql_mcc.zip
"""

from pathlib import Path

import gymnasium as gym
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

from sb3_hfql import HFQL

output = Path("runs/examples/train_and_evaluate")

# The default rule base: a uniform 14 x 14 grid of triangular sets learning by FQL(lambda 0.95),
# q starting at 100.
model = HFQL("MountainCarContinuous-v0", seed=0)
model.learn(total_timesteps=50_000)
print(f"trained for {model.num_timesteps:,} steps with {model.n_rules} rules")

eval_env = Monitor(gym.make("MountainCarContinuous-v0"))
eval_env.reset(seed=0)  # the same evaluation episodes on every run
mean_reward, std_reward = evaluate_policy(model, eval_env, n_eval_episodes=10, deterministic=True)
print(f"mean reward over 10 episodes: {mean_reward:.1f} +/- {std_reward:.1f} (solved: 90)")

path = output / "hfql_mcc.zip"
model.save(path)
loaded = HFQL.load(path)

# Every learned array is in the saved policy, so the loaded model acts as the trained one.
observations = [eval_env.observation_space.sample() for _ in range(100)]
actions, _ = model.predict(observations, deterministic=True)
loaded_actions, _ = loaded.predict(observations, deterministic=True)
assert (actions == loaded_actions).all()
print(f"saved {path}; the loaded model takes the same actions on 100 random observations")
