"""Issue 18's learner levers, one at a time: chosen on tuning seeds, reported on others.

Each lever is an HFQL option (ours, not the paper's) with the paper's behaviour as its "off" value:

- ``step_size_decay`` (kappa): per-rule step sizes alpha / n_i**kappa;
- ``exploration_visits`` (c): per-rule exploration max(epsilon, c / (c + n_i));
- ``action_centres``: 5 or 7 candidate actions per Box dimension instead of 3 (Box tasks only);
- ``replay``: experience replay through the rule base (``replay_buffer_size``, ``replay_steps``);
- ``angle_inputs``: (cos, sin) pairs read as angles (``"auto"``; Acrobot only: Pendulum's shipped
  section reads its angle already, and no other task has such a pair).
- ``q_average_steps``: the greedy policy acts on q averaged over about 2,000 or 20,000 env steps
  (not Pendulum, whose shipped section has it on);
- ``tilings``: fuzzy tile coding, 4 or 8 shifted copies of a uniform grid (the issue's option for 4+
  inputs: CartPole, and Acrobot read through its angles; not LunarLander, whose 8 inputs leave 2 sets
  per input in the default grid, so that every rule of every copy is active everywhere; and
  MountainCar-v0, the classic tile-coding task). On CartPole and Acrobot it replaces the grown
  rule base by the tiled uniform grid; MountainCar-v0's section is a uniform grid already, copied.

Two phases, never mixing seeds:

1. ``--phase tune``: every candidate value of every lever, alone on top of the task's shipped
   settings (its hfql.yml section, else the defaults), on training seeds 0-4 with evaluation env
   seeds 500+ (``TUNE_EPISODES`` greedy episodes). A candidate's score on a task is its median
   final return over the seeds, as a share of the way from a random policy to the zoo's score;
   a lever's default is the candidate (off included) with the best mean share over the tasks.
2. ``--phase report``: the shipped settings, and each lever at the value phase 1 chose, on
   training seeds 100-104 with evaluation env seeds 1000+ (``REPORT_EPISODES`` episodes):
   mean, worst seed and 95 % interval per task. A lever whose chosen value is its "off" value
   is reported as such and not rerun.

Times are the training CPU seconds of the one-thread worker (evaluation excluded).

    python benchmarks/levers.py --phase tune --workers 2     # results/levers_tuning.{md,json}
    python benchmarks/levers.py --phase report --workers 2   # results/levers.{md,json}
    python benchmarks/levers.py --quick                      # seconds: the CI smoke

The tilings lever came after Acrobot's section shipped (the angle lever turned on), so its runs and
the shipped rows they compare with were made in their own directory, ``--out-dir
benchmarks/results/levers_tilings --envs CartPole,Acrobot,MountainCar --levers tilings``: the main files keep
the shipped rows every earlier lever was measured against.
``q_average_steps`` came later still (2026-12-25): ``--out-dir benchmarks/results/levers_q_average
--levers q_average_steps --rerun-shipped``, its shipped rows run again on today's sections.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from harness import (
    build_model,
    chosen_names,
    command_line,
    evaluate,
    make_env,
    run_jobs,
    seed_summary,
    write_report,
)
from tasks import OUT_DIR, TARGETS, random_score, task_for

from sb3_hfql.hyperparams import tuned_hyperparameters
from sb3_hfql.zoo import TUNING_EVAL_SEED_BASE

TUNE_SEEDS = (0, 1, 2, 3, 4)
TUNE_EVAL_SEED_BASE = TUNING_EVAL_SEED_BASE  # 500: the zoo objective's held-out env seeds
TUNE_EPISODES = 20
REPORT_SEEDS = (100, 101, 102, 103, 104)
REPORT_EVAL_SEED_BASE = 1000
REPORT_EPISODES = 50
BOX_TASKS = ("MountainCarContinuous", "Pendulum")
# The tasks whose shipped settings read (cos, sin) pairs as they are when the lever was measured:
# Acrobot's defaults (its section, which ships since, is that lever turned on).
ANGLE_TASKS = ("Acrobot",)
# The tasks of 4 inputs (Acrobot's shipped section reads its 6 as 4: two angles, two velocities),
# and MountainCar-v0, whose shipped section is a uniform grid (12 x 12): tile coding's textbook task.
TILING_TASKS = ("CartPole", "Acrobot", "MountainCar")

# lever -> (its "off" value: the paper's behaviour, the candidates tried on the tuning seeds)
LEVERS: dict[str, tuple[Any, tuple[Any, ...]]] = {
    "step_size_decay": (0.0, (0.5, 0.8)),
    "exploration_visits": (0.0, (10.0, 100.0)),
    "action_centres": (None, (5, 7)),
    # a lever of two settings: its values are the keyword arguments themselves
    "replay": (
        {},
        (
            {"replay_buffer_size": 20_000, "replay_steps": 1},
            {"replay_buffer_size": 20_000, "replay_steps": 4},
        ),
    ),
    "angle_inputs": (None, ("auto",)),
    "tilings": (1, (4, 8)),
    # the greedy policy acting on q averaged over about 2,000 or 20,000 env steps (Pendulum's shipped
    # section has it on already, so not Pendulum)
    "q_average_steps": (None, (2_000, 20_000)),
}


def applies(lever: str, task: str) -> bool:
    if lever == "action_centres":
        return task in BOX_TASKS
    if lever == "angle_inputs":
        return task in ANGLE_TASKS
    if lever == "tilings":
        return task in TILING_TASKS
    if lever == "q_average_steps":
        return task != "Pendulum"
    return True


def shipped_config(name: str) -> str:
    """ "tuned" when hfql.yml ships the task's section, else "default"."""
    try:
        tuned_hyperparameters(TARGETS[name].env_id)
    except KeyError:
        return "default"
    return "tuned"


def run_job(job: tuple[str, str, Any, int, str, bool]) -> dict[str, Any]:
    """One training run: task, lever (or "shipped"), its value, training seed, phase, quick."""
    name, lever, value, seed, phase, quick = job
    task, budgets, settings = task_for(name, quick)
    config = shipped_config(name)
    params = dict(settings[config])
    if "env_wrapper" in params:
        task = replace(task, env_wrapper=params.pop("env_wrapper"))
    if isinstance(value, dict):
        params.update(value)
    elif lever != "shipped":
        params[lever] = value
    episodes = 2 if quick else (TUNE_EPISODES if phase == "tune" else REPORT_EPISODES)
    seed_base = TUNE_EVAL_SEED_BASE if phase == "tune" else REPORT_EVAL_SEED_BASE
    model = build_model(task, "hfql", seed, params)
    started = time.process_time()
    model.learn(budgets[config])
    seconds = time.process_time() - started
    envs = [make_env(task, "hfql", evaluation=True) for _ in range(episodes)]
    final, _, _ = evaluate(model, envs, seed_base)
    for env in envs:
        env.close()
    model.env.close()
    return dict(
        task=name,
        lever=lever,
        value=value,
        seed=seed,
        phase=phase,
        config=config,
        budget=budgets[config],
        final_return=final,
        train_seconds=seconds,
        n_rules=int(model.n_rules),
    )


def describe(result: dict) -> str:
    return (
        f"{result['task']:>21} {result['lever']}={result['value']} seed {result['seed']}: "
        f"{result['final_return']:.1f} ({result['train_seconds']:.1f} s, {result['n_rules']} rules)"
    )


def share(name: str, value: float, randoms: dict[str, float]) -> float:
    """The way from a random policy to the zoo's score that a return covers (1: the zoo's)."""
    low, high = randoms[name], TARGETS[name].zoo_score
    return (value - low) / (high - low)


def tune_jobs(tasks: list[str], seeds: tuple[int, ...], levers: list[str], quick: bool) -> list[tuple]:
    jobs = [(name, "shipped", None, seed, "tune", quick) for name in tasks for seed in seeds]
    for lever in levers:
        _, candidates = LEVERS[lever]
        for value in candidates:
            jobs += [
                (name, lever, value, seed, "tune", quick)
                for name in tasks
                if applies(lever, name)
                for seed in seeds
            ]
    return jobs


def choose(rows: list[dict], tasks: list[str], randoms: dict[str, float]) -> dict[str, dict]:
    """Per lever: every candidate's median per task, its mean share, and the winner (off included)."""
    grouped: dict[tuple[str, str, str], list[float]] = {}
    for row in rows:
        if row["task"] in tasks:
            grouped.setdefault((row["task"], row["lever"], repr(row["value"])), []).append(
                row["final_return"]
            )
    medians = {key: statistics.median(finals) for key, finals in grouped.items()}
    choices = {}
    for lever, (off, candidates) in LEVERS.items():
        if not any(row["lever"] == lever for row in rows):
            continue
        scored = {}
        for value in (off, *candidates):
            shares = []
            for name in tasks:
                if not applies(lever, name):
                    continue
                key = (name, "shipped", repr(None)) if value == off else (name, lever, repr(value))
                shares.append(share(name, medians[key], randoms))
            scored[repr(value)] = (value, float(np.mean(shares)) if shares else float("nan"))
        best_key = max(scored, key=lambda k: scored[k][1])
        choices[lever] = dict(
            off=off,
            chosen=scored[best_key][0],
            mean_share={k: v[1] for k, v in scored.items()},
            medians={
                f"{name} {value!r}": medians[
                    (name, "shipped", repr(None)) if value == off else (name, lever, repr(value))
                ]
                for value in (off, *candidates)
                for name in tasks
                if applies(lever, name)
            },
        )
    return choices


def runs_sentence(args, seconds: float, seeds, seed_base: int, episodes: int) -> str:
    """The command, its time, and the seeds and episodes of one phase's results file."""
    return (
        f"Command: `{command_line('levers.py', args.command)}` ({seconds / 60:.1f} min on 2 cores"
        " for the runs it made; the other rows are kept from the results file). "
        f"Training seeds {list(seeds)}, evaluation env seeds {seed_base}+ ({episodes} greedy episodes)."
    )


def tune_report(args, rows, tasks, randoms, choices, seconds) -> list[str]:
    lines = [
        "# Learner levers: the choice on the tuning seeds",
        "",
        runs_sentence(args, seconds, args.tune_seeds, TUNE_EVAL_SEED_BASE, args.episodes["tune"])
        + " Each cell: the median final return over the seeds "
        "(its share of the way from random to the zoo's score). Each lever is applied alone on top "
        "of the task's shipped settings (hfql.yml's section, else the defaults), at the shipped budget.",
        "",
        "| lever | value | " + " | ".join(tasks) + " | mean share |",
        "|---|---|" + "---|" * len(tasks) + "---|",
    ]
    for lever, choice in choices.items():
        off, candidates = LEVERS[lever]
        for value in (off, *candidates):
            cells = []
            for name in tasks:
                key = f"{name} {value!r}"
                if key in choice["medians"]:
                    median = choice["medians"][key]
                    cells.append(f"{median:.1f} ({100 * share(name, median, randoms):.0f} %)")
                else:
                    cells.append("n/a")
            mark = " **chosen**" if repr(value) == repr(choice["chosen"]) else ""
            label = f"{value!r} (off)" if value == off else repr(value)
            mean = choice["mean_share"][repr(value)]
            lines.append(f"| {lever} | {label}{mark} | " + " | ".join(cells) + f" | {100 * mean:.1f} % |")
    lines += [
        "",
        "Random policies (the 0 % of the share): "
        + ", ".join(f"{name} {randoms[name]:.1f}" for name in tasks)
        + "; the zoo's scores (100 %): "
        + ", ".join(f"{name} {TARGETS[name].zoo_score:g}" for name in tasks)
        + ".",
    ]
    return lines


def report_jobs(tasks, seeds, choices, levers, quick) -> list[tuple]:
    jobs = [(name, "shipped", None, seed, "report", quick) for name in tasks for seed in seeds]
    for lever in levers:
        choice = choices[lever]
        if repr(choice["chosen"]) == repr(choice["off"]):
            continue
        jobs += [
            (name, lever, choice["chosen"], seed, "report", quick)
            for name in tasks
            if applies(lever, name)
            for seed in seeds
        ]
    return jobs


def cell(rows: list[dict]) -> dict[str, Any]:
    return dict(seed_summary(rows), rules=max(r["n_rules"] for r in rows))


def final_report(args, rows, tasks, randoms, choices, seconds) -> list[str]:
    lines = [
        "# Learner levers, one at a time, on seeds the choice never saw",
        "",
        runs_sentence(args, seconds, args.report_seeds, REPORT_EVAL_SEED_BASE, args.episodes["report"])
        + " The values were chosen by `--phase tune` on training seeds "
        f"{list(args.tune_seeds)} and env seeds {TUNE_EVAL_SEED_BASE}+ (results/levers_tuning.md). Each cell: "
        "mean final return ± 95 % t interval, worst seed in brackets, then the change of the mean "
        "against the shipped row. Every lever is applied alone on top of the shipped settings.",
        "",
        "| lever | value | " + " | ".join(tasks) + " |",
        "|---|---|" + "---|" * len(tasks),
    ]
    shipped = {
        name: cell([r for r in rows if r["task"] == name and r["lever"] == "shipped"]) for name in tasks
    }
    lines.append(
        "| shipped settings | - | "
        + " | ".join(f"{c['mean']:.1f} ± {c['half']:.1f} [{c['worst']:.1f}]" for c in shipped.values())
        + " |"
    )
    verdicts = []
    for lever, choice in choices.items():
        if repr(choice["chosen"]) == repr(choice["off"]):
            lines.append(
                f"| {lever} | off (chosen on the tuning seeds) | " + " | ".join("-" for _ in tasks) + " |"
            )
            continue
        cells, changes = [], []
        for name in tasks:
            if not applies(lever, name):
                cells.append("n/a")
                continue
            c = cell([r for r in rows if r["task"] == name and r["lever"] == lever])
            change = c["mean"] - shipped[name]["mean"]
            changes.append(share(name, c["mean"], randoms) - share(name, shipped[name]["mean"], randoms))
            cells.append(f"{c['mean']:.1f} ± {c['half']:.1f} [{c['worst']:.1f}] ({change:+.1f})")
        lines.append(f"| {lever} | {choice['chosen']!r} | " + " | ".join(cells) + " |")
        verdicts.append(
            f"- {lever}={choice['chosen']!r}: mean change of the share {100 * float(np.mean(changes)):+.1f} "
            f"points over {len(changes)} tasks; "
            + ("wins" if np.mean(changes) > 0 else "loses")
            + " on the reporting seeds."
        )
    lines += ["", "## Verdicts", "", *verdicts]
    lines += [
        "",
        "Training CPU seconds per run (mean, shipped row): "
        + ", ".join(f"{name} {shipped[name]['seconds']:.1f} s" for name in tasks)
        + ".",
    ]
    return lines


def kept_runs(path: Path, levers: list[str], tasks: list[str], keep_shipped: bool) -> list[dict]:
    """The runs of the levers not rerun now (and, with keep_shipped, the shipped settings' runs)
    on these tasks, from an earlier results file (none if it is missing)."""
    if not path.exists():
        return []
    runs = json.loads(path.read_text())["rows"]["runs"]
    return [
        run
        for run in runs
        if run["task"] in tasks and run["lever"] not in levers and (run["lever"] != "shipped" or keep_shipped)
    ]


def without_kept(jobs: list[tuple], kept: list[dict]) -> list[tuple]:
    """The jobs whose (task, lever, value, seed) no kept run already measured."""
    done = {(r["task"], r["lever"], repr(r["value"]), r["seed"]) for r in kept}
    return [job for job in jobs if (job[0], job[1], repr(job[2]), job[3]) not in done]


def main(argv: list[str] | None = None) -> Path:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--phase", choices=("tune", "report", "both"), default="both")
    parser.add_argument("--envs", default=",".join(TARGETS), help="comma-separated task names")
    parser.add_argument(
        "--levers",
        default=",".join(LEVERS),
        help="comma-separated levers to run; the results of the others are kept from the files",
    )
    parser.add_argument(
        "--rerun-shipped",
        action="store_true",
        help="train the shipped settings again rather than keep their runs from the results file",
    )
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--quick", action="store_true", help="tiny budgets and two seeds: a smoke test")
    parser.add_argument("--out-dir", type=Path, default=OUT_DIR)
    args = parser.parse_args(argv)
    args.command = sys.argv[1:] if argv is None else list(argv)
    tasks = chosen_names(parser, args.envs, sorted(TARGETS), "task")
    levers = chosen_names(parser, args.levers, list(LEVERS), "lever")
    args.episodes = dict(tune=2, report=2) if args.quick else dict(tune=TUNE_EPISODES, report=REPORT_EPISODES)
    args.tune_seeds = TUNE_SEEDS[:2] if args.quick else TUNE_SEEDS
    args.report_seeds = REPORT_SEEDS[:2] if args.quick else REPORT_SEEDS
    suffix = "_quick" if args.quick else ""
    randoms = {name: random_score(name, args.quick) for name in tasks}
    tuning_json = args.out_dir / f"levers_tuning{suffix}.json"
    if args.phase in ("tune", "both"):
        started = time.perf_counter()
        kept = kept_runs(tuning_json, levers, tasks, not args.rerun_shipped)
        jobs = without_kept(tune_jobs(tasks, args.tune_seeds, levers, args.quick), kept)
        rows = kept + run_jobs(run_job, jobs, args.workers, describe=describe)
        choices = choose(rows, tasks, randoms)
        lines = tune_report(args, rows, tasks, randoms, choices, time.perf_counter() - started)
        write_report(args.out_dir, f"levers_tuning{suffix}", lines, args, dict(runs=rows, choices=choices))
    if args.phase in ("report", "both"):
        if not tuning_json.exists():
            parser.error(f"{tuning_json} is missing: run --phase tune first")
        choices = json.loads(tuning_json.read_text())["rows"]["choices"]
        started = time.perf_counter()
        kept = kept_runs(args.out_dir / f"levers{suffix}.json", levers, tasks, not args.rerun_shipped)
        jobs = without_kept(report_jobs(tasks, args.report_seeds, choices, levers, args.quick), kept)
        rows = kept + run_jobs(run_job, jobs, args.workers, describe=describe)
        lines = final_report(args, rows, tasks, randoms, choices, time.perf_counter() - started)
        write_report(args.out_dir, f"levers{suffix}", lines, args, dict(runs=rows, choices=choices))
    return args.out_dir


if __name__ == "__main__":
    main()
