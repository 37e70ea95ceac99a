"""Start from rules an expert wrote (HFQL.from_rules), then let HFQL refine them.

Run: python examples/expert_rules.py   (a few seconds)
Writes: runs/examples/expert_rules/rules.yml
"""

from pathlib import Path

import gymnasium as gym
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

from sb3_hfql import HFQL

output = Path("runs/examples/expert_rules")
output.mkdir(parents=True, exist_ok=True)

# "Push the way the car moves", for a 3 x 5 grid of triangular sets. A rule names sets by word;
# an input it does not name matches every set; later rules override earlier ones and `default`.
spec = """
grid: [3, 5]
inputs:
  - position
  - name: velocity
    labels: [LEFT, SLOW-LEFT, STILL, SLOW-RIGHT, RIGHT]
default: 1
rules:
  - if: {velocity: LEFT}
    then: -1
  - IF velocity is SLOW-LEFT THEN push -1   # the text form that model.rules() prints
"""
(output / "rules.yml").write_text(spec)

# The chosen action of each rule starts 1 above the others (q_init + margin), so it is greedy.
model = HFQL.from_rules("MountainCarContinuous-v0", output / "rules.yml", seed=0)
names = {"input_names": ["position", "velocity"], "action_names": ["push"]}
print(model.rules(**names, labels={"velocity": ["LEFT", "SLOW-LEFT", "STILL", "SLOW-RIGHT", "RIGHT"]}))

eval_env = Monitor(gym.make("MountainCarContinuous-v0"))
eval_env.reset(seed=0)  # the same evaluation episodes on every run
written, _ = evaluate_policy(model, eval_env, n_eval_episodes=5)
model.learn(20_000)
refined, _ = evaluate_policy(model, eval_env, n_eval_episodes=5)
print(f"\nmean reward over 5 episodes: {written:.1f} as written, {refined:.1f} after 20,000 steps")
