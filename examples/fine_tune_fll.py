"""Start from a hand-written fuzzylite controller (HFQL.from_fll), fine-tune it, export it back.

The controller, examples/data/mountain_car.fll, is what a control engineer might write for
MountainCarContinuous: three triangles on position and on velocity, and "push the way the car
moves". HFQL maps it onto a 3 x 3 rule base whose greedy policy is exactly that controller,
learns from there (growing up to 30 rules), and writes the result as .fll and as C.

Run: python examples/fine_tune_fll.py   (a few seconds)
Writes: runs/examples/fine_tune_fll/{fine_tuned.fll, fine_tuned.c, fine_tuned.h}
"""

from pathlib import Path

import gymnasium as gym
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

from sb3_hfql import HFQL
from sb3_hfql.deploy import export_c, export_fll

controller = Path(__file__).resolve().parent / "data" / "mountain_car.fll"
output = Path("runs/examples/fine_tune_fll")
output.mkdir(parents=True, exist_ok=True)
env = Monitor(gym.make("MountainCarContinuous-v0"))

# q starts at q_init with each rule's action one `margin` above the others: greedy = the file.
model = HFQL.from_fll(controller, env, seed=0, q_init=5.0, max_rules=30, exploration_initial_eps=0.05)
print(f"imported {controller.name}: {model.n_rules} rules on a {model.policy.grid} grid")
before, _ = evaluate_policy(model, env, n_eval_episodes=5, deterministic=True)
print(f"as written:  mean return {before:7.2f}")

model.learn(5_000)
after, _ = evaluate_policy(model, env, n_eval_episodes=5, deterministic=True)
print(f"fine-tuned:  mean return {after:7.2f} with {model.n_rules} rules")

fll = export_fll(
    model, output / "fine_tuned.fll", input_names=["position", "velocity"], action_names=["force"]
)
source, header = export_c(model, output / "fine_tuned.c", input_names=["position", "velocity"])
print(f"wrote {fll}, {source} and {header}")
print("\n".join(fll.read_text().splitlines()[:12]))
