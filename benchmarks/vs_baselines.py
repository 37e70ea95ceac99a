"""HFQL against Stable-Baselines3's DQN and SAC on five control tasks.

Every (task, algorithm, seed) run trains for a fixed budget of env steps, evaluating the greedy
policy every ``eval_every`` steps on held-out env seeds (1000, 1001, ...: never used in
training) and once more, on more episodes, at the end. It reports the final evaluation (mean
over seeds with a 95 % t-interval), the env steps and the training wall-clock (evaluation
excluded) to the first evaluation at or above the task's threshold, the total training
wall-clock, and the learned parameter count: for HFQL ``n_rules * n_actions`` q-values, for a
network the sum of its parameter sizes (DQN's q-net; SAC's actor and critics; target copies
excluded). Output: ``benchmarks/results/vs_baselines.md`` (table and goals),
``vs_baselines.json`` (raw numbers) and ``vs_baselines_<task>.png`` (learning curves).

Run (the committed results; one worker, about 50 min of one CPU core):

    .venv/bin/python benchmarks/vs_baselines.py --workers 1

CI smoke (tiny budgets, seconds; writes ``vs_baselines_quick*`` and never the committed files):

    .venv/bin/python benchmarks/vs_baselines.py --quick

Other options: ``--tasks MountainCar,RobotNav`` ``--algos hfql,dqn`` ``--seeds 5``
``--workers N`` (default: one per CPU) ``--backend ray --ray-address auto`` (needs
``pip install "sb3-hfql[ray]"``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import platform
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from harness import (
    ALGOS,
    Task,
    command_line,
    interval95,
    median_or_none,
    plot_curves,
    run,
    run_jobs,
)
from tasks import TASKS, quick_task


# ---------------------------------------------------------------------------------------------
# Arguments
# ---------------------------------------------------------------------------------------------
@dataclass
class Args:
    tasks: str = "all"
    """comma-separated task names (see TASKS), or "all\""""
    algos: str = "hfql,dqn,sac"
    """comma-separated algorithms; SAC runs only on tasks with continuous actions"""
    seeds: int = 5
    """training seeds 0 .. seeds-1 per task and algorithm"""
    workers: int = 0
    """worker processes running seeds in parallel (0: one per CPU); 1 runs them in this process"""
    backend: str = "process"
    """"process" (concurrent.futures) or "ray" (a Ray cluster, see --ray-address)"""
    ray_address: str | None = None
    """address given to ray.init(), e.g. "auto" or "ray://host:10001"; None starts a local Ray"""
    quick: bool = False
    """CI smoke: tiny budgets and evaluations, 2 seeds, results written as vs_baselines_quick*"""
    out_dir: str = os.path.join(os.path.dirname(os.path.abspath(__file__)), "results")
    """where the markdown table, the JSON and the PNGs go"""
    report_only: bool = False
    """run nothing: rewrite the table and the plots from the JSON already in --out-dir"""
    merge: bool = False
    """rerun only the --tasks x --algos cells and keep every other cell of the JSON in --out-dir"""


# ---------------------------------------------------------------------------------------------
# Tasks and hyperparameters
# ---------------------------------------------------------------------------------------------
# ---------------------------------------------------------------------------------------------
# Running many
# ---------------------------------------------------------------------------------------------
def run_job(job: tuple[str, str, int, bool]) -> dict[str, Any]:
    """Picklable entry point of a worker: (task name, algorithm, seed, quick)."""
    name, algo, seed, quick = job
    task = quick_task(TASKS[name]) if quick else TASKS[name]
    return run(task, algo, seed)


# ---------------------------------------------------------------------------------------------
# Statistics and reports
# ---------------------------------------------------------------------------------------------
def summarise(results: list[dict], tasks: dict[str, Task]) -> dict[str, dict[str, dict]]:
    summary: dict[str, dict[str, dict]] = {}
    for name in tasks:
        for algo in ALGOS:
            runs = sorted(
                (r for r in results if r["task"] == name and r["algo"] == algo), key=lambda r: r["seed"]
            )
            if not runs:
                continue
            mean, half = interval95([r["final_metric"] for r in runs])
            ret_mean, ret_half = interval95([r["final_return"] for r in runs])
            succ_mean, succ_half = interval95([r["final_success"] for r in runs])
            summary.setdefault(name, {})[algo] = dict(
                seeds=len(runs),
                budget=runs[0]["budget"],
                final_mean=mean,
                final_ci95=half,
                final_return_mean=ret_mean,
                final_return_ci95=ret_half,
                final_success_mean=succ_mean,
                final_success_ci95=succ_half,
                reached=sum(r["steps_to_threshold"] is not None for r in runs),
                median_steps_to_threshold=median_or_none([r["steps_to_threshold"] for r in runs]),
                median_seconds_to_threshold=median_or_none([r["seconds_to_threshold"] for r in runs]),
                mean_train_seconds=float(np.mean([r["train_seconds"] for r in runs])),
                mean_steps_per_second=float(np.mean([r["steps_per_second"] for r in runs])),
                parameters=int(np.max([r["parameters"] for r in runs])),  # HFQL: its largest rule base
                n_rules=None if algo != "hfql" else int(np.max([r["n_rules"] for r in runs])),
            )
    return summary


def _against(summary: dict, tasks: dict[str, Task], other: str):
    """(task name, HFQL's summary, the other algorithm's) for every task where both ran."""
    for name in tasks:
        algos = summary.get(name, {})
        if "hfql" in algos and other in algos:
            yield name, algos["hfql"], algos[other]


def goals(summary: dict, tasks: dict[str, Task]) -> list[dict[str, Any]]:
    """The issue's goals, each with met True/False and the numbers behind it."""
    out = []
    for name, hfql, dqn in _against(summary, tasks, "dqn"):
        h_steps, d_steps = hfql["median_steps_to_threshold"], dqn["median_steps_to_threshold"]
        h_secs, d_secs = hfql["median_seconds_to_threshold"], dqn["median_seconds_to_threshold"]
        # DQN not reaching within its budget shows "fewer" only if HFQL got there within it.
        fewer = h_steps is not None and h_steps < (d_steps if d_steps is not None else dqn["budget"] + 1)
        # DQN not reaching: compare with its whole training time, the least it would have needed.
        d_secs_bound = d_secs if d_secs is not None else dqn["mean_train_seconds"]
        ratio = None if h_secs is None else d_secs_bound / max(h_secs, 1e-9)
        out.append(
            dict(
                goal=f"{name}: HFQL reaches the threshold in fewer env steps than DQN",
                met=bool(fewer),
                numbers=(
                    f"median steps to threshold: HFQL {_steps(h_steps, hfql)}, DQN {_steps(d_steps, dqn)}"
                    + ("" if d_steps is not None else f" within its {dqn['budget']:,}-step budget")
                ),
            )
        )
        out.append(
            dict(
                goal=f"{name}: HFQL reaches the threshold in at least 10x less wall-clock than DQN",
                met=bool(ratio is not None and ratio >= 10.0),
                numbers=(
                    f"median training seconds to threshold: HFQL {_secs(h_secs)}, DQN "
                    + (
                        _secs(d_secs)
                        if d_secs is not None
                        else f"not reached in {dqn['mean_train_seconds']:.0f} s"
                    )
                    + ("" if ratio is None else f" (ratio {'>=' if d_secs is None else ''}{ratio:.1f}x)")
                ),
            )
        )
    if "RobotNav" in summary and "hfql" in summary["RobotNav"]:
        nav = summary["RobotNav"]["hfql"]
        out.append(
            dict(
                goal="RobotNav: HFQL >= 90 % success on held-out layouts (env seeds 1000+)",
                met=bool(nav["final_success_mean"] >= 0.9),
                numbers=(
                    f"final success {100 * nav['final_success_mean']:.1f} % +- {100 * nav['final_success_ci95']:.1f} "
                    f"(95 % CI, {nav['seeds']} seeds x {tasks['RobotNav'].final_episodes} episodes), "
                    f"{nav['n_rules']} rules at most (budget {tasks['RobotNav'].settings('hfql').get('max_rules')})"
                ),
            )
        )
    return out


def sac_comparisons(summary: dict, tasks: dict[str, Task]) -> list[str]:
    """One line per task with both HFQL and SAC: who reached the threshold in fewer steps / seconds."""
    lines = []
    for name, hfql, sac in _against(summary, tasks, "sac"):
        h_steps, s_steps = hfql["median_steps_to_threshold"], sac["median_steps_to_threshold"]
        if s_steps is None:
            verdict = f"SAC does not reach the threshold within its {sac['budget']:,} steps"
        elif h_steps is None or s_steps < h_steps:
            verdict = "SAC needs fewer env steps"
        elif s_steps == h_steps:
            verdict = "both need the same env steps"
        else:
            verdict = "HFQL needs fewer env steps"
        lines.append(
            f"- {name}: {verdict}: median steps to threshold HFQL {_steps(h_steps, hfql)}, "
            f"SAC {_steps(s_steps, sac)}; training seconds to it HFQL "
            f"{_secs(hfql['median_seconds_to_threshold'])}, SAC {_secs(sac['median_seconds_to_threshold'])}."
        )
    return lines


def _steps(value: float | None, algo_summary: dict) -> str:
    reached = f" ({algo_summary['reached']}/{algo_summary['seeds']} seeds reached)"
    return ("not reached" if value is None else f"{value:,.0f}") + reached


def _secs(value: float | None) -> str:
    return "not reached" if value is None else f"{value:.1f} s"


def write_markdown(path: str, summary: dict, goal_list: list, tasks: dict[str, Task], meta: dict) -> None:
    lines = [
        "# HFQL against DQN and SAC",
        "",
        f"Regenerate: `{meta['command']}` ({meta['seeds']} seeds per cell, {meta['workers']} worker(s), "
        f"{meta['wall_clock_minutes']:.1f} min wall-clock on {meta['machine']}). Raw numbers: "
        f"`{meta['json']}`; learning curves: `vs_baselines_<task>.png`.",
        *[
            f"Then rerun with `{r['command']}` ({r['wall_clock_minutes']:.1f} min, {r['workers']} worker(s)): "
            f"{', '.join(r['cells'])}."
            for r in meta.get("reruns", [])
        ],
        "",
        "Final = greedy evaluation after the whole budget on held-out env seeds (1000, 1001, ...), mean "
        "over seeds +- the 95 % t-interval. Steps / time to threshold = the first periodic evaluation "
        "at or above the threshold (median over seeds, a seed that never reaches counting as infinite; "
        "training wall-clock, evaluations excluded). Params = learned numbers (HFQL: rules x actions "
        "q-values; networks: parameter count, target copies excluded).",
        "",
        "| task (threshold) | algo | budget | final return | final success | steps to threshold "
        "| time to threshold | train time | steps/s | params |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, task in tasks.items():
        for algo, s in summary.get(name, {}).items():
            reduced = " (reduced)" if algo == "sac" else ""
            steps = (
                "not reached"
                if s["median_steps_to_threshold"] is None
                else f"{s['median_steps_to_threshold']:,.0f}"
            )
            lines.append(
                f"| {name} ({_fmt_threshold(task)}) | {algo.upper()} | {s['budget']:,}{reduced} "
                f"| {_num(s['final_return_mean'])} +- {_num(s['final_return_ci95'])} "
                + (
                    f"| {100 * s['final_success_mean']:.0f} % +- {100 * s['final_success_ci95']:.0f} "
                    if task.reports_success
                    else "| - "
                )
                + f"| {steps} ({s['reached']}/{s['seeds']}) | {_secs(s['median_seconds_to_threshold'])} "
                f"| {s['mean_train_seconds']:.1f} s | {s['mean_steps_per_second']:,.0f} | {s['parameters']:,}"
                + (f" ({s['n_rules']} rules)" if s["n_rules"] is not None else "")
                + " |"
            )
    lines += ["", "## Goals", ""]
    for goal in goal_list:
        lines.append(f"- **{'MET' if goal['met'] else 'NOT MET'}**: {goal['goal']}. {goal['numbers']}.")
    comparisons = sac_comparisons(summary, tasks)
    if comparisons:
        lines += ["", "## HFQL against SAC (not among the goals)", "", *comparisons]
    lines += ["", "## Thresholds", ""]
    for task in tasks.values():
        lines.append(f"- {task.name} (`{task.env_id}`): {_fmt_threshold(task)}, {task.threshold_note}.")
    lines += ["", "## Settings", ""]
    for task in tasks.values():
        lines.append(
            f"- {task.name}: HFQL `{_kwargs(task.settings('hfql')) or 'defaults'}`; DQN `{_kwargs(task.dqn)}`"
            + (f" on {task.dqn_bins} actions per action dimension" if "sac" in task.budgets else "")
            + (f"; SAC `{_kwargs(task.sac) or 'defaults'}`" if "sac" in task.budgets else "")
            + f"; evaluation every {task.eval_every:,} steps on {task.eval_episodes} episodes, "
            f"final on {task.final_episodes}"
            + (f", episodes capped at {task.eval_max_steps} steps" if task.eval_max_steps else "")
            + "."
        )
    lines += ["", *meta.get("notes", [])]
    with open(path, "w") as handle:
        handle.write("\n".join(lines).rstrip() + "\n")


def _num(value: float) -> str:
    return f"{value:.1f}" if abs(value) >= 10 or math.isnan(value) else f"{value:.2f}"


def _fmt_threshold(task: Task) -> str:
    return f"return >= {task.threshold:g}" if task.metric == "return" else f"success >= {task.threshold:.0%}"


def _kwargs(params: dict) -> str:
    return ", ".join(f"{k}={v}" for k, v in params.items())


# ---------------------------------------------------------------------------------------------
# Main
# ---------------------------------------------------------------------------------------------
def parse_args(argv: list[str] | None = None) -> Args:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    for spec in dataclasses.fields(Args):
        flag = "--" + spec.name.replace("_", "-")
        if spec.type in ("bool", bool):
            parser.add_argument(flag, action="store_true", default=spec.default)
        else:
            kind: Callable = int if spec.type in ("int", int) else str
            parser.add_argument(flag, type=kind, default=spec.default)
    return Args(**vars(parser.parse_args(argv)))


def select(spec: str, known: list[str] | tuple[str, ...], what: str) -> list[str]:
    chosen = list(known) if spec == "all" else [item.strip() for item in spec.split(",") if item.strip()]
    unknown = [item for item in chosen if item not in known]
    if unknown:
        raise SystemExit(f"unknown {what} {unknown}; expected some of {list(known)} or 'all'")
    return chosen


def main(argv: list[str] | None = None) -> dict[str, Any]:
    args = parse_args(argv)
    started = time.perf_counter()
    stem = "vs_baselines_quick" if args.quick else "vs_baselines"
    if args.report_only:
        with open(os.path.join(args.out_dir, f"{stem}.json")) as handle:
            stored = json.load(handle)
        results, meta = stored["runs"], stored["meta"]
        names = [name for name in TASKS if any(r["task"] == name for r in results)]
        tasks = {name: quick_task(TASKS[name]) if args.quick else TASKS[name] for name in names}
        meta["notes"] = NOTES if not args.quick else []
        return write_reports(args.out_dir, stem, results, tasks, meta)
    names = select(args.tasks, list(TASKS), "task(s)")
    algos = select(args.algos, ALGOS, "algorithm(s)")
    seeds = 2 if args.quick and args.seeds == Args.seeds else args.seeds
    tasks = {name: quick_task(TASKS[name]) if args.quick else TASKS[name] for name in names}
    jobs = [
        (name, algo, seed, args.quick)
        for name in names
        for algo in algos
        if algo in tasks[name].budgets
        for seed in range(seeds)
    ]
    # Longest first, so parallel workers finish together (steps over a rough speed).
    speed = {"hfql": 10_000.0, "dqn": 600.0, "sac": 140.0}
    jobs.sort(key=lambda job: -tasks[job[0]].budgets[job[1]] / speed[job[1]])
    workers = args.workers or os.cpu_count() or 1
    print(f"{len(jobs)} runs on {workers if args.backend == 'process' else 'ray'} worker(s)", file=sys.stderr)
    results = run_jobs(run_job, jobs, workers, args.backend, args.ray_address)
    wall_clock = time.perf_counter() - started

    command = command_line("vs_baselines.py", sys.argv[1:] if argv is None else argv)
    meta = dict(
        command=command.strip(),
        seeds=seeds,
        workers=workers if args.backend == "process" else f"ray ({args.ray_address or 'local'})",
        wall_clock_minutes=wall_clock / 60,
        machine=f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, torch threads 1",
        json=f"{stem}.json",
        notes=NOTES if not args.quick else [],
    )
    if args.merge:
        results, tasks, meta = merged(args.out_dir, stem, results, tasks, meta)
    out = write_reports(args.out_dir, stem, results, tasks, meta)
    print(f"wrote {args.out_dir}/{stem}.md, .json, _<task>.png in {wall_clock / 60:.1f} min", file=sys.stderr)
    return out


def merged(out_dir: str, stem: str, results: list[dict], tasks: dict[str, Task], meta: dict):
    """The stored run with this run's (task, algorithm) cells replaced; the rerun is noted in meta."""
    path = os.path.join(out_dir, f"{stem}.json")
    if not os.path.exists(path):
        raise SystemExit(f"--merge needs an earlier run to merge into, and {path} does not exist")
    with open(path) as handle:
        stored = json.load(handle)
    fresh = {(r["task"], r["algo"]) for r in results}
    kept = [r for r in stored["runs"] if (r["task"], r["algo"]) not in fresh]
    names = [name for name in TASKS if name in tasks or any(r["task"] == name for r in kept)]
    rerun = dict(
        command=meta["command"],
        cells=sorted(f"{task} {algo}" for task, algo in fresh),
        workers=meta["workers"],
        wall_clock_minutes=meta["wall_clock_minutes"],
    )
    combined = dict(stored["meta"], notes=meta["notes"], reruns=[*stored["meta"].get("reruns", []), rerun])
    quick = stem.endswith("_quick")
    return kept + results, {n: quick_task(TASKS[n]) if quick else TASKS[n] for n in names}, combined


def write_reports(out_dir: str, stem: str, results: list[dict], tasks: dict[str, Task], meta: dict) -> dict:
    """The JSON of raw numbers, the markdown table with the goals, one PNG per task."""
    summary = summarise(results, tasks)
    goal_list = goals(summary, tasks)
    os.makedirs(out_dir, exist_ok=True)
    with open(os.path.join(out_dir, f"{stem}.json"), "w") as handle:
        json.dump(
            dict(
                meta=meta,
                tasks={name: dataclasses.asdict(task) for name, task in tasks.items()},
                summary=summary,
                goals=goal_list,
                runs=sorted(results, key=lambda r: (r["task"], r["algo"], r["seed"])),
            ),
            handle,
            indent=1,
            default=repr,  # schedules (LinearSchedule) as their repr
        )
    write_markdown(os.path.join(out_dir, f"{stem}.md"), summary, goal_list, tasks, meta)
    for name, task in tasks.items():
        plot_curves(os.path.join(out_dir, f"{stem}_{name}.png"), task, results)
    return dict(summary=summary, goals=goal_list, results=results, wall_clock=60 * meta["wall_clock_minutes"])


NOTES: list[str] = [
    "## Notes",
    "",
    "- DQN: RL Baselines3 Zoo's tuned MountainCar-v0 settings on the three mountain cars; the zoo has "
    "no DQN entry for RobotNav or LaneKeeping, which get its tuned LunarLander-v3 settings (gradient "
    "steps per env step halved to the MountainCar ratio, 0.5, for time). Continuous actions are "
    "discretised to 3 values per dimension, HFQL's own candidate actions (9 on RobotNav).",
    "- SAC: the zoo's tuned MountainCarContinuous-v0 settings (gSDE) on both continuous mountain cars, "
    "SB3's defaults (50k buffer) elsewhere. Its budget is reduced to 5,000 steps everywhere (at about "
    "140 steps/s on this CPU, 5 seeds x 4 tasks is already a quarter of the run); the zoo trains it for "
    "50,000 steps on MountainCarContinuous-v0. Read its rows as 'where SAC is after 5k steps', not "
    "as its final performance.",
    "- DQN budgets are below HFQL's on some tasks (time again). A DQN that does not reach the "
    "threshold within its budget counts as needing more steps only where HFQL reached it within that "
    "same budget; its wall-clock is then bounded below by its whole training time.",
    "- HFQL settings: the tuned ones shipped in `sb3_hfql/hyperparams/hfql.yml` (RobotNav's and "
    "LaneKeeping's from `benchmarks/robot_nav_tuning.py`: `vs_baselines_tuning_RobotNav.md`, "
    "`vs_baselines_tuning_LaneKeeping.md`). RobotNav uses a "
    "hierarchical rule base capped at 2,000 rules (the issue's budget), split one input at a time, so "
    "memory (rule arrays sized by the budget) and time per step stay bounded. Those sweeps train on "
    "the seeds used here (0-4) and score on held-out env seeds, as this table does; DQN's and SAC's "
    "settings are the zoo's and SB3's, not tuned here.",
    "- Steps to threshold can only be a multiple of the evaluation interval: every HFQL seed on "
    "LaneKeeping was above 295 at the first evaluation (500 steps), so it may need fewer.",
    "- Wall-clock is training only (evaluations excluded), one process per run with torch limited to "
    "one thread, on a 2-core machine whose other core was running other jobs: ratios are more "
    "reliable than absolute seconds.",
]


if __name__ == "__main__":
    main()
