"""``make demo``: train HFQL on MountainCarContinuous-v0, evaluate it, save it, show its rules and plots.

Run: ``python -m sb3_hfql.demo [--steps 50000] [--seed 0] [--output-dir runs/demo]``
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor

from sb3_hfql import HFQL

INPUTS = ["position", "velocity"]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=50_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--output-dir", type=Path, default=Path("runs/demo"))
    args = parser.parse_args(argv)
    out = args.output_dir
    out.mkdir(parents=True, exist_ok=True)

    env = Monitor(gym.make("MountainCarContinuous-v0"), str(out / "monitor"))
    model = HFQL("FuzzyPolicy", env, seed=args.seed, verbose=0)
    print(f"Training HFQL on MountainCarContinuous-v0 for {args.steps:,} steps ({model.n_rules} rules)")
    model.learn(args.steps, progress_bar=True)

    eval_env = Monitor(gym.make("MountainCarContinuous-v0"))
    eval_env.reset(seed=args.seed + 1000)
    mean, std = evaluate_policy(model, eval_env, n_eval_episodes=10, deterministic=True)
    assert isinstance(mean, float) and isinstance(std, float)
    verdict = "solved" if mean >= 90 else "not solved"
    print(
        f"Deterministic evaluation over 10 episodes: {mean:.1f} +- {std:.1f} ({verdict}; the threshold is 90)"
    )

    path = out / "hfql_mountaincar_continuous.zip"
    model.save(path)
    json_path, _ = model.export(out / "hfql_mountaincar_continuous")
    print(f"Saved the model to {path} (SB3 zip; HFQL.load) and {json_path} (pickle-free; HFQL.from_export)")

    print("\nThe ten most visited rules:")
    print(model.rules(input_names=INPUTS, action_names=["push"], sort_by="visits", top=10))

    from sb3_hfql.plotting import plot_all

    plots = plot_all(model, out / "plots", monitor_dir=out, input_names=INPUTS, action_names=["push"])
    print("\nPlots: " + ", ".join(str(p) for p in plots.values()))


if __name__ == "__main__":
    main()
