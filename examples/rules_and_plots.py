"""Read a trained rule base: its rules as text and as a Markdown table, and its plots.

Run: python examples/rules_and_plots.py   (a few seconds; needs matplotlib)
Writes: runs/examples/rules_and_plots/rules.md and plots/*.png
"""

from pathlib import Path

import gymnasium as gym
from stable_baselines3.common.monitor import Monitor

from sb3_hfql import HFQL
from sb3_hfql.plotting import plot_all

output = Path("runs/examples/rules_and_plots")
output.mkdir(parents=True, exist_ok=True)
names = {"input_names": ["position", "velocity"], "action_names": ["push"]}

# Monitor writes every episode to monitor.csv: plot_all draws the learning curve from it.
env = Monitor(gym.make("MountainCarContinuous-v0"), str(output / "monitor"))
model = HFQL("FuzzyPolicy", env, seed=0).learn(50_000)

rules = model.rules(**names, sort_by="visits", top=5)
print(rules)  # the text form: R<index>  IF position is ... AND velocity is ... THEN push ... (q = ...)

(output / "rules.md").write_text(model.rules(**names).to_markdown() + "\n")

# Each rule is plain data too.
rule = rules[0]
conditions = ", ".join(f"{s.input} {s.label} [{s.low:.3g}, {s.high:.3g}]" for s in rule.sets)
print(f"\nthe most visited rule, R{rule.index}: {conditions} -> {rule.action_label}, q = {rule.value:.2f}")

paths = plot_all(model, output / "plots", monitor_dir=output, **names)
print("\nwrote", output / "rules.md", "and", ", ".join(path.name for path in paths.values()))
