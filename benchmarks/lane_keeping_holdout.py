"""LaneKeeping on many held-out episodes: mean return, the share of early failures, the worst seed.

Run (what ``results/lane_keeping_holdout.md`` came from; about 3 minutes on one core):

    python benchmarks/lane_keeping_holdout.py

HFQL with the settings shipped for ``sb3_hfql/LaneKeeping-v0`` in ``sb3_hfql/hyperparams/hfql.yml``
(chosen by ``robot_nav_tuning.py`` on training seeds 0-4) is trained at their budget on the
reporting seeds 100-104, which the choice never saw, then evaluated greedily on ``--episodes``
held-out episodes per seed (episode k resets with env seed 1000 + k). An episode is an **early
failure** when it ends (the car leaves the road: ``terminated``) before step ``--early-step``
(default 30; the episodes last 300 steps). The 20-episode score of ``vs_baselines.py`` hides
these: a failure at step 15 costs about 285 of 300 in one episode of twenty.
``--quick`` trains 2 seeds for 1,000 steps and evaluates 5 episodes into a temporary folder (CI).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from harness import EVAL_SEED_BASE, greedy_episodes, interval95

ENV_ID = "sb3_hfql/LaneKeeping-v0"
RESULTS = Path(__file__).resolve().parent / "results"
REPORTING_SEEDS = (100, 101, 102, 103, 104)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seeds", type=int, default=5, help="training seeds 100 .. 100 + seeds - 1")
    parser.add_argument("--episodes", type=int, default=100, help="held-out evaluation episodes per seed")
    parser.add_argument(
        "--early-step", type=int, default=30, help="an episode that ends before it fails early"
    )
    parser.add_argument(
        "--budget", type=int, default=None, help="env steps (default: the packaged n_timesteps)"
    )
    parser.add_argument("--quick", action="store_true", help="2 seeds, 1,000 steps, 5 episodes (CI smoke)")
    parser.add_argument("--out-dir", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    if args.quick:
        args.seeds, args.episodes, args.budget = 2, 5, 1_000
        args.out_dir = Path(tempfile.mkdtemp(prefix="lane_keeping_"))
    if args.seeds < 1 or args.episodes < 1 or args.early_step < 1:
        parser.error(
            f"--seeds, --episodes and --early-step must be at least 1, got "
            f"{args.seeds}, {args.episodes}, {args.early_step}"
        )
    return args


def episodes(model, env, n: int) -> tuple[list[float], list[int], list[bool]]:
    """``n`` greedy episodes, episode k reset with seed 1000 + k: returns, lengths, terminated flags."""
    played = greedy_episodes(model, env, n)
    return [e["ret"] for e in played], [e["steps"] for e in played], [e["terminated"] for e in played]


def run_seed(seed: int, args: argparse.Namespace) -> dict:
    import gymnasium as gym
    import torch

    import sb3_hfql  # noqa: F401  (registers the env ids)
    from sb3_hfql import HFQL
    from sb3_hfql.hyperparams import tuned_hyperparameters

    torch.set_num_threads(1)
    settings = tuned_hyperparameters(ENV_ID)
    budget = int(args.budget or float(tuned_hyperparameters(ENV_ID, with_run_keys=True)["n_timesteps"]))
    model = HFQL("FuzzyPolicy", gym.make(ENV_ID), seed=seed, **settings)
    started = time.process_time()
    model.learn(budget)
    train_seconds = time.process_time() - started
    env = gym.make(ENV_ID)
    returns, lengths, ended = episodes(model, env, args.episodes)
    env.close()
    model.env.close()
    early = [t and n < args.early_step for t, n in zip(ended, lengths, strict=True)]
    result = dict(
        seed=seed,
        budget=budget,
        settings={k: (list(v) if isinstance(v, tuple) else v) for k, v in settings.items()},
        returns=returns,
        lengths=lengths,
        terminated=ended,
        mean_return=float(np.mean(returns)),
        early_failures=int(sum(early)),
        any_failures=int(sum(ended)),
        train_seconds=train_seconds,
    )
    print(
        f"seed {seed}: mean {result['mean_return']:.1f}, early failures {result['early_failures']}/"
        f"{args.episodes}, off the road {result['any_failures']}, {train_seconds:.1f} s",
        file=sys.stderr,
        flush=True,
    )
    return result


def report(results: list[dict], args: argparse.Namespace, command: str, minutes: float) -> str:
    means = [r["mean_return"] for r in results]
    mean, half = interval95(means)
    worst = min(results, key=lambda r: r["mean_return"])
    n_episodes = sum(len(r["returns"]) for r in results)
    early = sum(r["early_failures"] for r in results)
    failed = sum(r["any_failures"] for r in results)
    all_returns = [x for r in results for x in r["returns"]]
    lines = [
        "# LaneKeeping on held-out episodes: mean return and early failures",
        "",
        f"Command: `{command}` ({minutes:.1f} min). HFQL with the packaged `{ENV_ID}` settings "
        f"(`{results[0]['settings']}`, {results[0]['budget']:,} steps), chosen by "
        "`benchmarks/robot_nav_tuning.py` on training seeds 0-4; trained here on seeds "
        f"{', '.join(str(r['seed']) for r in results)}, which the choice never saw. Each seed is evaluated "
        f"greedily on {args.episodes} held-out episodes (env seeds {EVAL_SEED_BASE}-"
        f"{EVAL_SEED_BASE + args.episodes - 1}). **Early failure**: the episode ends with the car off the "
        f"road (`terminated`) before step {args.early_step} of 300. ± is the 95 % t interval over seeds.",
        "",
        "| seed | mean return | min episode return | early failures | off the road at any step | train CPU time |",
        "|---|---|---|---|---|---|",
        *[
            f"| {r['seed']} | {r['mean_return']:.1f} | {min(r['returns']):.1f} | "
            f"{r['early_failures']}/{len(r['returns'])} ({100 * r['early_failures'] / len(r['returns']):.0f} %) | "
            f"{r['any_failures']}/{len(r['returns'])} | {r['train_seconds']:.1f} s |"
            for r in results
        ],
        "",
        f"- Mean return over seeds: **{mean:.1f} ± {half:.1f}**; over all {n_episodes} episodes "
        f"{np.mean(all_returns):.1f} (median {np.median(all_returns):.1f}).",
        f"- Early failures: **{early} of {n_episodes} episodes ({100 * early / n_episodes:.1f} %)**; "
        f"off the road at any step: {failed} ({100 * failed / n_episodes:.1f} %).",
        f"- Worst seed: {worst['seed']}, mean {worst['mean_return']:.1f}, "
        f"{worst['early_failures']} early failures of {len(worst['returns'])}.",
    ]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> list[dict]:
    args = parse_args(argv)
    started = time.perf_counter()
    results = [run_seed(seed, args) for seed in REPORTING_SEEDS[: args.seeds]]
    if args.seeds > len(REPORTING_SEEDS):
        results += [run_seed(seed, args) for seed in range(105, 100 + args.seeds)]
    minutes = (time.perf_counter() - started) / 60
    command = "python benchmarks/lane_keeping_holdout.py" + (" --quick" if args.quick else "")
    if not args.quick and (args.seeds, args.episodes, args.early_step) != (5, 100, 30):
        command += f" --seeds {args.seeds} --episodes {args.episodes} --early-step {args.early_step}"
    text = report(results, args, command, minutes)
    args.out_dir.mkdir(parents=True, exist_ok=True)
    name = "lane_keeping_holdout"
    (args.out_dir / f"{name}.md").write_text(text)
    (args.out_dir / f"{name}.json").write_text(json.dumps(results, indent=1))
    print(text, file=sys.stderr)
    return results


if __name__ == "__main__":
    main()
