"""How HFQL's greedy episodes end early on CartPole-v1: the cart leaving the rail or the pole falling.

Run (the committed file; about 1 minute):

    .venv/bin/python benchmarks/episode_ends.py --workers 2

It trains CartPole-v1's configuration (``--config tuned``: hfql.yml's section, as
``classic_control.py`` runs it; ``default``: ``HFQL(env_id)``) on training seeds 100-104 (``--seeds``,
``--seed-offset``), with the same budget, then plays the same 50 final greedy episodes as
``classic_control.py`` (env seeds 1000+), so each seed's mean return is that table's final return.
For each episode that ends before the time limit it records the step and what ended it: the cart
past ``x_threshold`` (2.4) or the pole past ``theta_threshold_radians`` (12 degrees), both read from
the env. It also gives the rules each run ends with and the range its rule base reads the cart
position on (the observation space's ±4.8 unless the settings narrow it). An analysis, not a tuning:
it chooses nothing.

CI smoke (tiny budget, one seed, two episodes; writes ``episode_ends_quick*``):

    .venv/bin/python benchmarks/episode_ends.py --quick
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from harness import (
    EVAL_SEED_BASE,
    build_model,
    command_line,
    greedy_episodes,
    interval95,
    make_env,
    run_jobs,
    write_report,
)
from tasks import task_for

TASK = "CartPole"
CONFIGS = ("tuned", "default")


def ending(env: Any, observation: np.ndarray) -> str:
    """What ended a CartPole episode that terminated: ``"cart"`` past the rail's end or ``"pole"``."""
    cartpole = env.unwrapped
    if abs(float(observation[0])) > cartpole.x_threshold:
        return "cart"
    if abs(float(observation[2])) > cartpole.theta_threshold_radians:
        return "pole"
    return "other"


def run_job(job: tuple[str, int, bool]) -> dict[str, Any]:
    """Train one seed of ``config``, then play the final episodes; picklable for the workers."""
    import torch

    torch.set_num_threads(1)
    config, seed, quick = job
    task, budgets, settings = task_for(TASK, quick)
    model = build_model(task, "hfql", seed, dict(settings[config]))
    model.learn(budgets[config])
    env = make_env(task, "hfql", evaluation=True)
    limit = env.spec.max_episode_steps
    played = greedy_episodes(model, env, task.final_episodes)
    returns = [episode["ret"] for episode in played]
    ends = [
        dict(episode=k, step=episode["steps"], cause=ending(env, episode["last"]))
        for k, episode in enumerate(played)
        if episode["terminated"] and episode["steps"] < limit
    ]
    env.close()
    model.env.close()
    low, high = model.policy.obs_low.numpy(), model.policy.obs_high.numpy()
    return dict(
        config=config,
        seed=seed,
        budget=budgets[config],
        returns=returns,
        ends=ends,
        n_rules=int(model.n_rules),
        cart_range=[float(low[0]), float(high[0])],
    )


def report_lines(results: list[dict], command: str, minutes: float, episodes: int) -> list[str]:
    lines = [
        "# How greedy CartPole-v1 episodes end early",
        "",
        f"Command: `{command}` ({minutes:.1f} min). Each seed's {episodes} final greedy episodes on env "
        f"seeds {EVAL_SEED_BASE}+, the episodes of `classic_control.py`'s final return. *Early*: ended "
        "before the time limit; *cart*: past the rail's end (|x| > 2.4), *pole*: past 12 degrees.",
        "",
        "| config | seed | mean return | early ends | by the cart | by the pole | median step of an early end "
        "| rules | cart position read on |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for result in sorted(results, key=lambda r: (CONFIGS.index(r["config"]), r["seed"])):
        ends = result["ends"]
        causes = [end["cause"] for end in ends]
        step = f"{np.median([end['step'] for end in ends]):.0f}" if ends else "-"
        low, high = result["cart_range"]
        lines.append(
            f"| {result['config']} | {result['seed']} | {np.mean(result['returns']):.1f} | {len(ends)} "
            f"| {causes.count('cart')} | {causes.count('pole')} | {step} | {result['n_rules']:,} "
            f"| [{low:.2f}, {high:.2f}] |"
        )
    lines += ["", "Over the seeds:", ""]
    for config in CONFIGS:
        runs = [r for r in results if r["config"] == config]
        if not runs:
            continue
        mean, half = interval95([float(np.mean(r["returns"])) for r in runs])
        causes = [end["cause"] for r in runs for end in r["ends"]]
        total = sum(len(r["returns"]) for r in runs)
        spread = f" ± {half:.1f}" if len(runs) > 1 else ""
        lines.append(
            f"- **{config}**: mean return {mean:.1f}{spread}; {len(causes)} of {total} episodes end "
            f"early, {causes.count('cart')} by the cart and {causes.count('pole')} by the pole."
        )
    return lines


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--config", default="tuned", help="tuned, default or both as 'tuned,default'")
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument(
        "--seed-offset", type=int, default=100, help="the first training seed (100: reporting)"
    )
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--quick", action="store_true", help="tiny budget, one seed (the CI smoke)")
    parser.add_argument("--out-dir", type=Path, default=Path(__file__).parent / "results")
    args = parser.parse_args(argv)
    configs = [c.strip() for c in args.config.split(",")]
    unknown = sorted(set(configs) - set(CONFIGS))
    if unknown:
        parser.error(f"unknown config(s) {unknown}; choose from {list(CONFIGS)}")
    if args.seeds < 1 or args.seed_offset < 0:
        parser.error("--seeds must be at least 1 and --seed-offset at least 0")
    seeds = range(args.seed_offset, args.seed_offset + (1 if args.quick else args.seeds))
    started = time.perf_counter()
    results = run_jobs(
        run_job,
        [(config, seed, args.quick) for config in configs for seed in seeds],
        args.workers,
        describe=lambda r: (
            f"{r['config']:>8} seed {r['seed']}: {np.mean(r['returns']):.1f}, {len(r['ends'])} early"
        ),
    )
    task, _, _ = task_for(TASK, args.quick)
    lines = report_lines(
        results,
        command_line("episode_ends.py", sys.argv[1:] if argv is None else argv),
        (time.perf_counter() - started) / 60,
        task.final_episodes,
    )
    write_report(args.out_dir, "episode_ends_quick" if args.quick else "episode_ends", lines, args, results)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
