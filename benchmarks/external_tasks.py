"""Two tasks from a suite nobody here wrote, chosen before any tuning: HFQL's defaults against SAC.

Chosen on 2026-12-18, before any HFQL run on them, and never tuned for: Gymnasium's MuJoCo
``InvertedPendulum-v5`` (4 inputs, one Box action) and ``InvertedDoublePendulum-v5`` (9 inputs,
one Box action). Both have unbounded observation spaces, so HFQL measures its bounds from a
warm-up rollout (``observation_bounds=None``), as a new user's first call would.

- HFQL: ``HFQL(env_id)`` with every default, 50,000 steps.
- SAC: the RL Zoo has no SAC section for these tasks; SB3's defaults with a 50k buffer and
  learning after 1,000 steps (``harness.SAC_DEFAULTS``, as for RobotNav), 20,000 steps.

Training seeds 100-104 (``--seed-offset 105``: 105-109, a second check); greedy evaluation on
held-out env seeds 1000+ (``FINAL_EPISODES`` episodes). ``--seed-offset`` below 100 trains on
tuning seeds instead and evaluates on the tuning env seeds, 500+. Times are training CPU seconds
of the one-thread worker (evaluations excluded).
Needs MuJoCo: ``pip install "mujoco>=3.3,<3.4"`` (``make install`` does it; the 4.x wheels on
this index lack their core).

    python benchmarks/external_tasks.py --workers 2     # results/external_tasks.{md,json}
    python benchmarks/external_tasks.py --quick         # seconds: the CI smoke
    python benchmarks/external_tasks.py --algos hfql --known-ranges --workers 2
                                                        # results/external_tasks_known_ranges.{md,json}

``--known-ranges`` gives HFQL the ranges the tasks' own definitions state, and nothing tuned, as
``observation_bounds`` with every other input left infinite, so HFQL measures those as before
(``known_ranges``): the cart's rail (the slider joint's range in the MuJoCo model, read from the
env), InvertedPendulum's pole angle up to its termination threshold (0.2 rad, Gymnasium's
documentation) and InvertedDoublePendulum's sines and cosines ([-1, 1]). Why: the warm-up's random
episodes end within a few steps, so the measured box covers a fraction of the rail that a
balancing controller uses, and every observation past it reads as the box's edge.
``--hfql-section ENV_ID`` starts HFQL from another task's tuned section in ``hfql.yml``
(``CartPole-v1``'s, say: does a setting tuned on one balancing task carry over to another?),
at this task's budget.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from harness import (
    EVAL_SEED_BASE,
    SAC_DEFAULTS,
    Task,
    chosen_names,
    command_line,
    run,
    run_jobs,
    seed_summary,
    write_report,
)
from tasks import OUT_DIR

from sb3_hfql.hyperparams import tuned_env_ids, tuned_hyperparameters
from sb3_hfql.zoo import TUNING_EVAL_SEED_BASE

CHOSEN_ON = "2026-12-18"
SEEDS = (100, 101, 102, 103, 104)
REPORTING_SEEDS_FROM = 100  # no tuning ever trained on 100 and up; below it, tuning seeds
FINAL_EPISODES = 20
RANDOM_EPISODES = 20
POLE_ANGLE_LIMIT = 0.2  # rad: InvertedPendulum-v5 terminates past it (Gymnasium's documentation)
UNIT_INPUTS = {"InvertedDoublePendulum": (1, 2, 3, 4)}  # sin(q1), sin(q2), cos(q1), cos(q2)


def known_ranges(name: str) -> tuple[list[float], list[float]]:
    """``observation_bounds`` from the task's definition (see the docstring); inf: measured by HFQL."""
    import gymnasium as gym

    env = gym.make(TASKS[name].env_id)
    rail_low, rail_high = (float(x) for x in env.unwrapped.model.jnt_range[0])  # the slider joint
    n_inputs = env.observation_space.shape[0]
    env.close()
    low, high = [-np.inf] * n_inputs, [np.inf] * n_inputs
    low[0], high[0] = rail_low, rail_high  # the cart's position comes first in both tasks
    if name == "InvertedPendulum":
        low[1], high[1] = -POLE_ANGLE_LIMIT, POLE_ANGLE_LIMIT
    for k in UNIT_INPUTS.get(name, ()):
        low[k], high[k] = -1.0, 1.0
    return low, high


def _task(name: str, env_id: str) -> Task:
    return Task(
        name=name,
        env_id=env_id,
        metric="return",
        threshold=950.0 if name == "InvertedPendulum" else 9_000.0,
        threshold_note="95 % of the best return (1,000 steps upright) / 9,000 of ~9,350",
        budgets={"hfql": 50_000, "sac": 20_000},
        hfql={},  # every default
        dqn={},
        sac=SAC_DEFAULTS,
        eval_every=10_000,
        eval_episodes=5,
        final_episodes=FINAL_EPISODES,
        reports_success=False,
    )


TASKS = {
    "InvertedPendulum": _task("InvertedPendulum", "InvertedPendulum-v5"),
    "InvertedDoublePendulum": _task("InvertedDoublePendulum", "InvertedDoublePendulum-v5"),
}


def quick(task: Task) -> Task:
    return dataclasses.replace(
        task, budgets={"hfql": 600, "sac": 300}, eval_every=300, eval_episodes=1, final_episodes=2
    )


def run_job(job: tuple[str, str, int, bool, bool, str | None]) -> dict[str, Any]:
    name, algo, seed, is_quick, known, section = job
    task = quick(TASKS[name]) if is_quick else TASKS[name]
    params = dict(task.settings(algo))
    if algo == "hfql" and section is not None:  # another task's tuned settings, at this task's budget
        params.update(tuned_hyperparameters(section))
    if known and algo == "hfql":
        params["observation_bounds"] = known_ranges(name)
    if is_quick and algo == "sac":
        params.update(learning_starts=100, buffer_size=1_000, batch_size=64)
    return run(
        task, algo, seed, hyperparams=params, clock=time.process_time, eval_seed_base=eval_seed_base(seed)
    )


def random_return(task: Task, episodes: int) -> float:
    import gymnasium as gym

    env = gym.make(task.env_id)
    env.action_space.seed(0)
    returns = []
    for k in range(episodes):
        env.reset(seed=1000 + k)
        total, done = 0.0, False
        while not done:
            _, reward, terminated, truncated, _ = env.step(env.action_space.sample())
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
    env.close()
    return float(np.mean(returns))


def eval_seed_base(training_seed: int) -> int:
    """Held-out env seeds: 1000+ for the reporting seeds, the tuning ones (500+) below them."""
    return EVAL_SEED_BASE if training_seed >= REPORTING_SEEDS_FROM else TUNING_EVAL_SEED_BASE


def training_seeds(offset: int, is_quick: bool) -> tuple[int, ...]:
    """The training seeds from ``offset`` on: as many as ``SEEDS``, or the first for the smoke."""
    seeds = tuple(range(offset, offset + len(SEEDS)))
    return seeds[:1] if is_quick else seeds


def summary(rows: list[dict]) -> dict[str, Any]:
    return dict(
        seed_summary(rows), budget=rows[0]["budget"], size=max(r["n_rules"] or r["parameters"] for r in rows)
    )


def main(argv: list[str] | None = None) -> Path:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--tasks", default=",".join(TASKS))
    parser.add_argument("--algos", default="hfql,sac")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument(
        "--seed-offset",
        type=int,
        default=SEEDS[0],
        help="first of the 5 training seeds: 100 and up report (env seeds 1000+), 0-95 tune (500+)",
    )
    parser.add_argument(
        "--hfql-section", default=None, help="HFQL starts from this env id's tuned section (hfql.yml)"
    )
    parser.add_argument(
        "--known-ranges", action="store_true", help="HFQL with the ranges the tasks define (known_ranges)"
    )
    parser.add_argument("--out-dir", type=Path, default=OUT_DIR)
    args = parser.parse_args(argv)
    names = chosen_names(parser, args.tasks, TASKS, "task")
    algos = chosen_names(parser, args.algos, ("hfql", "sac"), "algorithm")
    seeds = training_seeds(args.seed_offset, args.quick)
    five = training_seeds(args.seed_offset, False)
    if args.seed_offset < 0 or (five[0] < REPORTING_SEEDS_FROM <= five[-1]):
        parser.error(
            f"--seed-offset {args.seed_offset}: the 5 seeds must all be tuning seeds (0 to "
            f"{REPORTING_SEEDS_FROM - 1}) or all reporting seeds ({REPORTING_SEEDS_FROM} and up)"
        )
    if args.hfql_section is not None and args.hfql_section not in tuned_env_ids():
        parser.error(f"--hfql-section {args.hfql_section!r}: hfql.yml has sections for {tuned_env_ids()}")
    jobs = [
        (name, algo, seed, args.quick, args.known_ranges, args.hfql_section)
        for name in names
        for algo in algos
        for seed in seeds
    ]
    started = time.perf_counter()
    rows = run_jobs(run_job, jobs, args.workers)
    wall = time.perf_counter() - started
    randoms = {name: random_return(TASKS[name], 2 if args.quick else RANDOM_EPISODES) for name in names}
    lines = [
        "# Two tasks nobody here designed: HFQL's defaults against SAC",
        "",
        f"Command: `{command_line('external_tasks.py', sys.argv[1:] if argv is None else argv)}` "
        f"({wall / 60:.1f} min on 2 cores). Tasks chosen on {CHOSEN_ON}, before any HFQL run on them, "
        f"and not tuned. Training seeds {list(seeds)}; greedy evaluation on held-out env seeds "
        f"{eval_seed_base(seeds[0])}+ "
        f"({quick(TASKS[names[0]]).final_episodes if args.quick else FINAL_EPISODES} episodes). "
        "± is the 95 % t interval over seeds; *share*: of the way from a random policy to SAC's mean; "
        "CPU: training seconds of the one-thread worker, per run.",
        "",
        "| task | algorithm | budget | final return | worst seed | share | CPU s | rules / params |",
        "|---|---|---|---|---|---|---|---|",
    ]
    hfql_label = f"HFQL ({args.hfql_section}'s section" if args.hfql_section else "HFQL (defaults"
    hfql_label += ", the known ranges)" if args.known_ranges else ")"
    if args.known_ranges:
        lines[2] += (
            " HFQL's `observation_bounds`: "
            + "; ".join(f"{name} {known_ranges(name)}" for name in names)
            + " (inf: measured by HFQL's warm-up)."
        )
    cells: dict[tuple[str, str], dict] = {}
    for name in names:
        for algo in algos:
            picked = [r for r in rows if r["task"] == name and r["algo"] == algo]
            cells[(name, algo)] = summary(picked)
        reference = cells.get((name, "sac"))
        for algo in algos:
            c = cells[(name, algo)]
            span = (reference["mean"] - randoms[name]) if reference else float("nan")
            share = (c["mean"] - randoms[name]) / span if span and np.isfinite(span) else float("nan")
            lines.append(
                f"| {TASKS[name].env_id} | {'SAC' if algo == 'sac' else hfql_label} | "
                f"{c['budget']:,} | {c['mean']:.1f} ± {c['half']:.1f} | {c['worst']:.1f} | "
                f"{f'{100 * share:.0f} %' if np.isfinite(share) else 'no SAC row'} | {c['seconds']:.1f} | "
                f"{c['size']:,} |"
            )
    lines += ["", "Random policy: " + ", ".join(f"{n} {randoms[n]:.1f}" for n in names) + "."]
    for name in names:
        if (name, "hfql") in cells and (name, "sac") in cells:
            h, s = cells[(name, "hfql")], cells[(name, "sac")]
            lines.append(
                f"- {name}: HFQL {h['mean']:.1f} vs SAC {s['mean']:.1f}; HFQL's CPU time is "
                f"{h['seconds'] / s['seconds']:.3f} of SAC's."
            )
    stem = "external_tasks" + ("_known_ranges" if args.known_ranges else "")
    stem += f"_{args.hfql_section.split('-v')[0].lower()}_section" if args.hfql_section else ""
    stem += f"_seeds{args.seed_offset}" if args.seed_offset != SEEDS[0] else ""
    stem += "_quick" if args.quick else ""
    write_report(args.out_dir, stem, lines, args, dict(runs=rows, randoms=randoms))
    return args.out_dir


if __name__ == "__main__":
    main()
