"""The HFQL sweeps behind the RobotNav and LaneKeeping settings of ``vs_baselines.py``.

Each candidate trains on seeds 0 .. seeds-1 for a budget and is evaluated greedily on held-out
env seeds (1000, 1001, ...) exactly as in ``vs_baselines.py``. Rows (candidate, budget)
accumulate in ``results/vs_baselines_tuning_<task>.json`` and the markdown table beside it, so
a sweep can be run in parts. One process, one core; about 30 s per RobotNav run of 200k steps.

Run (the committed tables):

    .venv/bin/python benchmarks/robot_nav_tuning.py --seeds 2 --only 0,8,10,12,14,20 --budget 200000
    .venv/bin/python benchmarks/robot_nav_tuning.py --seeds 5 --only 16 --budget 300000
    .venv/bin/python benchmarks/robot_nav_tuning.py --seeds 5 --only 21,22,23 --budget 200000
    .venv/bin/python benchmarks/robot_nav_tuning.py --seeds 5 --only 23,24 --budget 200000
    .venv/bin/python benchmarks/robot_nav_tuning.py --seeds 5 --only 23,24 --budget 200000 --seed-offset 5   # held out
    .venv/bin/python benchmarks/robot_nav_tuning.py --task LaneKeeping --seeds 2
    .venv/bin/python benchmarks/robot_nav_tuning.py --task LaneKeeping --seeds 5 --only 5
    .venv/bin/python benchmarks/robot_nav_tuning.py --task LaneKeeping --seeds 5 --only 5,10,11,12   # evaluations every 500 steps

Findings on RobotNav: the failures are collisions; lambda 0.9 makes the greedy policy swing
between 20 % and 95 % success over training; a hierarchical rule base over the full sensor
range stays near 70 %; clipping the ranges at 1.2 m (where obstacles matter) reaches about
90 % on some seeds, and gamma 0.95 with a slightly optimistic q_init makes it hold on all five
tuning seeds (row 23); on seeds 5-9, which tuning never saw, row 23 falls to about 89 %. Crisp
cells on the same partition (row 24, the setting of hfql.yml and vs_baselines.py) hold there.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np
from harness import evaluation_interval, run
from tasks import TASKS

RESULTS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results")

# Hierarchical rule bases only on RobotNav (the issue: at most 2,000 rules). The uniform
# [3, 3, 3, 3, 5] grid (405 rules), v0.1's RobotNav setting, is the reference first row.
# The candidates were written for v0.1's defaults (a uniform triangular grid, the variance policy,
# accumulating traces); past two inputs today's defaults differ (sb3_hfql.config.SCALED_DEFAULTS),
# so each run adds V01's value of every setting a candidate leaves out (pinned()), and each row
# means what it meant when it was measured. Rows are labelled by the candidate as written.
V01 = dict(membership="triangular", max_rules=None, expansion_policy="variance", trace_kind="accumulating")
_UNIFORM = dict(grid=[3, 3, 3, 3, 5], trace_lambda=0.9, q_init=0.0)
_HIERARCHICAL = dict(_UNIFORM, trace_lambda=0.5, max_rules=2000, split_dims="widest", splits_per_episode=2)
_RANGE_BOUNDS = ([0.0, 0.0, 0.0, 0.0, -3.1416], [0.4, 0.4, 0.4, 1.0, 3.1416])
_FOCUSED = dict(
    _HIERARCHICAL, grid=[3, 3, 3, 2, 5], expansion_policy="td_error", observation_bounds=_RANGE_BOUNDS
)
ROBOT_NAV = [
    _UNIFORM,
    dict(_UNIFORM, exploration_fraction=0.5, exploration_initial_eps=0.3, exploration_final_eps=0.02),
    dict(_UNIFORM, exploration_fraction=0.8, exploration_initial_eps=0.5, exploration_final_eps=0.0),
    dict(_UNIFORM, exploration_fraction=0.8, exploration_initial_eps=0.2, exploration_final_eps=0.05),
    dict(_UNIFORM, learning_rate=0.05),
    dict(_UNIFORM, learning_rate=0.02),
    dict(_UNIFORM, gamma=0.95),
    dict(_UNIFORM, trace_lambda=0.0),
    dict(_UNIFORM, trace_lambda=0.5),
    dict(_UNIFORM, learning_rate=0.02, gamma=0.95),
    # Hierarchical: grown by the expansion policy up to 2,000 rules, one dimension per split.
    dict(_HIERARCHICAL, expansion_policy="td_error"),
    dict(_HIERARCHICAL, expansion_policy="variance"),
    dict(_HIERARCHICAL, expansion_policy="disagreement"),
    dict(_HIERARCHICAL, expansion_policy="td_error", gamma=0.95),
    dict(_HIERARCHICAL, expansion_policy="td_error", grid=[2, 2, 2, 2, 3], splits_per_episode=4),
    dict(_HIERARCHICAL, expansion_policy="td_error", trace_lambda=0.0),
    # The partition where it matters: ranges clipped at 0.4 (1.2 m, the scripted controller's
    # caution distance; farther obstacles do not matter), 2 sets on the goal distance.
    _FOCUSED,
    dict(_FOCUSED, expansion_policy="disagreement"),
    dict(_FOCUSED, grid=[3, 3, 3, 3, 5]),
    dict(_FOCUSED, trace_lambda=0.0),
    dict(_UNIFORM, trace_lambda=0.5, grid=[3, 3, 3, 2, 5], observation_bounds=_RANGE_BOUNDS),
    # Stabilising the greedy policy, which otherwise swings between 20 % and 95 % over training.
    dict(_FOCUSED, gamma=0.95),
    dict(_FOCUSED, q_init=1.0),
    dict(_FOCUSED, gamma=0.95, q_init=1.0),
    # Crisp cells (HQL) on the same partition: a range cell either is near an obstacle or not,
    # and the greedy action stops swinging; replacing traces, as crisp cells with lambda need.
    dict(_FOCUSED, gamma=0.95, q_init=1.0, membership="crisp", trace_kind="replacing"),
]

# LaneKeeping: 4 inputs (lateral error, heading error, their rates), 1-D steering.
_NARROW_HEADING = ([-5.0, -0.5, -5.0, -2.0], [5.0, 0.5, 5.0, 2.0])
LANE_KEEPING_ROWS = [
    dict(),  # the defaults: grid 7 (2,401 rules), q_init 100, 3 action centres
    dict(trace_lambda=0.5, q_init=0.0),
    dict(grid=[7, 7, 3, 3], trace_lambda=0.5, q_init=0.0),
    dict(grid=[7, 7, 3, 3], trace_lambda=0.5, q_init=0.0, observation_bounds=_NARROW_HEADING),
    dict(grid=[7, 7, 3, 3], trace_lambda=0.5, q_init=0.0, action_centres=5),
    dict(grid=[7, 7, 3, 3], q_init=100.0),
    # Optimistic q (the default 100 = 1 / (1 - gamma), the most a step-reward of 1 can earn).
    dict(trace_lambda=0.5),
    dict(observation_bounds=_NARROW_HEADING),
    dict(grid=[7, 7, 5, 5]),
    dict(
        max_rules=2000,
        grid=[3, 3, 3, 3],
        split_dims="widest",
        splits_per_episode=4,
        expansion_policy="td_error",
    ),
    # Fewer, wider rules learn faster: the rates need only two sets, and a larger step size.
    dict(grid=[5, 5, 2, 2], q_init=100.0, learning_rate=0.3),
    dict(grid=[5, 5, 2, 2], q_init=100.0, learning_rate=0.3, trace_lambda=0.5),
    dict(grid=[5, 5, 3, 3], q_init=100.0, learning_rate=0.3),
]

LANE_KEEPING = LANE_KEEPING_ROWS
CANDIDATES = {"RobotNav": ROBOT_NAV, "LaneKeeping": LANE_KEEPING}


def pinned(params: dict) -> dict:
    """The candidate with V01's value of every setting it leaves out."""
    return {**params, **{key: value for key, value in V01.items() if key not in params}}


def describe(params: dict) -> str:
    return ", ".join(f"{k}={v}" for k, v in params.items()) or "defaults"


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--task", default="RobotNav", choices=sorted(CANDIDATES))
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument(
        "--seed-offset",
        type=int,
        default=0,
        help="first training seed: sweeps tune on 0, 1, ...; report chosen rows on seeds they never saw (e.g. 5)",
    )
    parser.add_argument(
        "--budget", type=int, default=None, help="env steps (default: the task's HFQL budget)"
    )
    parser.add_argument(
        "--only", default=None, help="comma-separated candidate indices (default: all; '' rewrites the table)"
    )
    args = parser.parse_args()

    import torch

    torch.set_num_threads(1)
    task = TASKS[args.task]
    candidates = CANDIDATES[args.task]
    indices = range(len(candidates)) if args.only is None else [int(i) for i in args.only.split(",") if i]
    budget = args.budget or task.budgets["hfql"]
    key = "final_success" if task.metric == "success" else "final_return"
    # Rows (one per candidate and budget) accumulate in the JSON over partial sweeps (--only);
    # a row whose settings no longer match its candidate is dropped.
    os.makedirs(RESULTS, exist_ok=True)
    stem = os.path.join(RESULTS, f"vs_baselines_tuning_{task.name}")
    stored: dict[str, dict] = {}
    if os.path.exists(stem + ".json"):
        with open(stem + ".json") as handle:
            stored = json.load(handle)
    for index in indices:
        params = candidates[index]
        started = time.perf_counter()
        seeds = list(range(args.seed_offset, args.seed_offset + args.seeds))
        runs = [run(task, "hfql", seed, hyperparams=pinned(params), budget=budget) for seed in seeds]
        row = f"{index}@{budget}" + (f"@seeds{seeds[0]}" if args.seed_offset else "")
        stored[row] = dict(
            settings=describe(params),
            budget=budget,
            seeds=seeds,
            finals=[r[key] for r in runs],
            returns=[r["final_return"] for r in runs],
            steps_to_threshold=[r["steps_to_threshold"] for r in runs],
            rules=max(r["n_rules"] for r in runs),
            eval_every=evaluation_interval(task, budget),
            train_seconds=float(np.mean([r["train_seconds"] for r in runs])),
        )
        entry = stored[row]
        print(
            index,
            entry["settings"],
            f"final {np.mean(entry['finals']):.3f} {entry['finals']}",
            f"({time.perf_counter() - started:.0f} s)",
            file=sys.stderr,
            flush=True,
        )
        with open(stem + ".json", "w") as handle:
            json.dump(stored, handle, indent=1)

    metric = "success" if task.metric == "success" else "return"
    lines = [
        f"# HFQL sweep on {task.name} ({task.env_id})",
        "",
        f"`python benchmarks/robot_nav_tuning.py --task {task.name} [--only i,j]`: each row trains on "
        f"seeds 0 .. n-1 for its budget, then evaluates greedily on {task.final_episodes} held-out episodes "
        f"(env seeds 1000+); threshold {metric} >= {task.threshold:g}. Raw numbers: "
        f"`{os.path.basename(stem)}.json`. Steps to threshold: the first periodic evaluation at or above "
        "it, per seed; rows without an evaluation interval were stored before it was recorded.",
        "",
        f"| # | settings | steps | training seeds | final {metric}: mean (per seed) | final return "
        "| steps to threshold | evaluated every | rules | train time |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]

    def order(item):  # "index@budget" or "index@budget@seedsN"
        index, budget, *rest = item[0].split("@")
        return int(index), int(budget), int(rest[0][5:]) if rest else 0

    for name, entry in sorted(stored.items(), key=order):
        index = int(name.split("@")[0])
        if index >= len(candidates) or entry["settings"] != describe(candidates[index]):
            continue
        finals = entry["finals"]
        reached = ", ".join("-" if s is None else f"{s:,}" for s in entry["steps_to_threshold"])
        every = f"{entry['eval_every']:,}" if "eval_every" in entry else "-"
        seeds = entry.get("seeds", list(range(len(finals))))
        lines.append(
            f"| {index} | `{entry['settings']}` | {entry['budget']:,} | {seeds[0]}-{seeds[-1]} "
            f"| {np.mean(finals):.3f} ({', '.join(f'{f:.2f}' for f in finals)}) "
            f"| {np.mean(entry['returns']):.1f} | {reached} | {every} "
            f"| {entry['rules']} | {entry['train_seconds']:.1f} s |"
        )
    with open(stem + ".md", "w") as handle:
        handle.write("\n".join(lines) + "\n")
    print(f"wrote {stem}.md", file=sys.stderr)


if __name__ == "__main__":
    main()
