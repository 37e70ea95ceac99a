"""Does q_init's default that follows the rewards transfer? Two tasks it was not chosen on.

Past two continuous inputs, the default ``q_init`` is ``median(reward) / (1 - gamma)`` of 500
random steps, kept within [0, 100] (``sb3_hfql.initial_values``). It was chosen on Acrobot-v1 and
LunarLander-v3 (``defaults_sweep.py --stem defaults_sweep_wide_q0``), where it is 0 and the old
default was 100. This script trains HFQL's defaults with the rule and with the old 100 on two
tasks past two inputs that the choice never saw, where the rule also moves q away from 100:

- ``sb3_hfql/RobotNav-v0`` (5 inputs; progress shaping, a cost a step, a goal bonus and a
  collision penalty): the rule resolves to 0. Its metric is the success rate.
- ``sb3_hfql/LaneKeeping-v0`` (highway-env, 4 inputs; rewards in [0, 1] a step): the rule
  resolves to what its median reward is worth, within [0, 100].

The tasks' budgets and evaluations are ``vs_baselines.py``'s (``benchmarks/tasks.py``); training
seeds 100-104, greedy evaluation on held-out env seeds 1000+; times are training CPU seconds of
the one-thread worker. LaneKeeping needs highway-env (``make install`` installs it).

    python benchmarks/q_init_transfer.py --workers 2     # results/q_init_transfer.{md,json}
    python benchmarks/q_init_transfer.py --quick         # seconds: the CI smoke
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from harness import chosen_names, command_line, interval95, run, run_jobs, seed_summary, write_report
from tasks import OUT_DIR, TASKS

SEEDS = (100, 101, 102, 103, 104)
NAMES = ("RobotNav", "LaneKeeping")
# The default (q_init=None: the rule) and the default before the rule, on every other default.
CONFIGS: dict[str, dict[str, Any]] = {"the rule (default)": {}, "q_init 100 (before)": {"q_init": 100.0}}


def task_of(name: str, is_quick: bool):
    task = TASKS[name]
    if is_quick:
        return dataclasses.replace(
            task, budgets={"hfql": 600}, eval_every=300, eval_episodes=1, final_episodes=2
        )
    return task


def run_job(job: tuple[str, str, int, bool]) -> dict[str, Any]:
    name, config, seed, is_quick = job
    task = task_of(name, is_quick)
    result = run(task, "hfql", seed, hyperparams=dict(CONFIGS[config]), clock=time.process_time)
    return dict(result, config=config)


def resolved_q_init(name: str, seeds: tuple[int, ...]) -> list[float]:
    """What the rule gives the task, per training seed (the rollout is seeded by the model's seed)."""
    from sb3_hfql import HFQL

    return [float(HFQL(TASKS[name].env_id, seed=seed).q_init) for seed in seeds]


def main(argv: list[str] | None = None) -> Path:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--tasks", default=",".join(NAMES), help=f"comma-separated of {list(NAMES)}")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--out-dir", type=Path, default=OUT_DIR)
    args = parser.parse_args(argv)
    names = chosen_names(parser, args.tasks, NAMES, "task")
    seeds = SEEDS[:1] if args.quick else SEEDS
    jobs = [(name, config, seed, args.quick) for name in names for config in CONFIGS for seed in seeds]
    started = time.perf_counter()
    rows = run_jobs(run_job, jobs, args.workers)
    wall = time.perf_counter() - started
    resolved = {name: resolved_q_init(name, seeds) for name in names}
    lines = [
        "# q_init's default that follows the rewards, on two tasks it was not chosen on",
        "",
        f"Command: `{command_line('q_init_transfer.py', sys.argv[1:] if argv is None else argv)}` "
        f"({wall / 60:.1f} min on 2 cores). Training seeds {list(seeds)}; greedy evaluation on held-out "
        "env seeds 1000+ (vs_baselines.py's episodes). ± is the 95 % t interval over seeds; CPU: "
        "training seconds of the one-thread worker, per run.",
        "",
        "| task | q_init (over the seeds) | final return | worst seed | success | worst seed's success | CPU s |",
        "|---|---|---|---|---|---|---|",
    ]
    for name in names:
        task = task_of(name, args.quick)
        for config in CONFIGS:
            picked = sorted(
                (r for r in rows if r["task"] == name and r["config"] == config), key=lambda r: r["seed"]
            )
            cell = seed_summary(picked)
            successes = [r["final_success"] for r in picked]
            low, high = min(resolved[name]), max(resolved[name])
            values = f"{low:.3g}" if low == high else f"{low:.3g} to {high:.3g}"
            shown = f"the rule: {values}" if not CONFIGS[config] else config
            if task.metric == "success" and all(s is not None for s in successes):
                mean, half = interval95([100.0 * float(s) for s in successes])
                success = f"{mean:.1f} ± {half:.1f} %"
                worst = f"{100.0 * min(float(s) for s in successes):.1f} %"
            else:
                success = worst = "-"
            lines.append(
                f"| {task.env_id} | {shown} | {cell['mean']:.1f} ± {cell['half']:.1f} | "
                f"{cell['worst']:.1f} | {success} | {worst} | {cell['seconds']:.1f} |"
            )
    lines += [
        "",
        "Budgets: " + ", ".join(f"{n} {task_of(n, args.quick).budgets['hfql']:,} steps" for n in names) + ".",
        "Per seed (final return): "
        + "; ".join(
            f"{n}, {c}: "
            + ", ".join(f"{r['final_return']:.1f}" for r in rows if r["task"] == n and r["config"] == c)
            for n in names
            for c in CONFIGS
        )
        + ".",
    ]
    finite = all(np.isfinite(r["final_return"]) for r in rows)
    stem = "q_init_transfer_quick" if args.quick else "q_init_transfer"
    write_report(args.out_dir, stem, lines, args, dict(runs=rows, resolved_q_init=resolved, finite=finite))
    return args.out_dir


if __name__ == "__main__":
    main()
