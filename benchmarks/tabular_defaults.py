"""HFQL's defaults on tabular tasks: ``HFQL(env)`` with nothing else set, and the candidates for them.

``benchmarks/tabular.py`` runs HFQL's QL with the textbook settings it shares with a numpy loop
(q_init 0, epsilon from 1 to 0.05). This script asks what a user gets who sets nothing: the same
four tasks and budgets (FrozenLake-v1 4x4 and 8x8, Taxi-v4, CliffWalking-v1 with 200 steps an
episode), ``HFQL(env, seed=seed)`` plus one candidate's settings, each trained table run greedily
for 100 episodes.

- ``--phase tune``: every candidate on training seeds 0-4, env seeds 5000+; the chosen one has the
  best mean share over the tasks (of the way from a random policy to the best candidate's mean on
  that task). ``--phase report``: the current defaults and the chosen candidate on training seeds
  100-104, env seeds 10000+ (``tabular.py``'s), which the choice never saw.

    python benchmarks/tabular_defaults.py --phase tune --workers 2
    python benchmarks/tabular_defaults.py --phase report --candidates "current;q0" --workers 2
    python benchmarks/tabular_defaults.py --quick       # a smoke test
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
import time
from typing import Any

import numpy as np
from harness import arguments_record, command_line, interval95, run_jobs
from stable_baselines3.common.env_util import make_vec_env
from tasks import OUT_DIR as RESULTS
from tasks import TABULAR_EVAL_EPISODES as EVAL_EPISODES
from tasks import TABULAR_EVAL_SEED_BASE as EVAL_SEED_BASE
from tasks import TABULAR_SEEDS as SEEDS
from tasks import TABULAR_TASKS as TASKS
from tasks import evaluate_table as evaluate

from sb3_hfql import HFQL

TUNING_SEEDS = (0, 1, 2, 3, 4)
TUNING_EVAL_SEED_BASE = 5_000
# On top of HFQL's defaults for a tabular space (nothing else given). q_init=100 was the default
# over every observation until 0.3; the choice made q_init=1 the tabular default.
CANDIDATES: dict[str, dict[str, Any]] = {
    "q100 (0.2's default)": dict(q_init=100.0),
    "q0": dict(q_init=0.0),
    "q1": dict(q_init=1.0),
    "q0, eps 1 over 50 %": dict(
        q_init=0.0, exploration_initial_eps=1.0, exploration_final_eps=0.05, exploration_fraction=0.5
    ),
    "q100, eps 1 over 50 %": dict(
        q_init=100.0, exploration_initial_eps=1.0, exploration_final_eps=0.05, exploration_fraction=0.5
    ),
}
DEFAULTS = "defaults"  # HFQL(env) as it is now: a row the report phase adds
CANDIDATES_AND_DEFAULTS = {**CANDIDATES, DEFAULTS: {}}


def run_job(job: tuple[str, str, int, int, int, int]) -> dict[str, Any]:
    task_name, label, seed, steps, episodes, eval_seed_base = job
    task = TASKS[task_name]
    wall, cpu = time.perf_counter(), time.process_time()
    model = HFQL(make_vec_env(task.make, n_envs=1, seed=seed), seed=seed, **CANDIDATES_AND_DEFAULTS[label])
    model.learn(steps)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    score = evaluate(task, lambda s: int(model.predict(s, deterministic=True)[0]), episodes, eval_seed_base)
    return dict(
        task=task_name, candidate=label, seed=seed, ret=score, wall_s=wall, cpu_s=cpu, q_init=model.q_init
    )


def random_return(task_name: str, episodes: int, eval_seed_base: int) -> float:
    task = TASKS[task_name]
    space = task.make().action_space
    space.seed(0)
    return evaluate(task, lambda s: int(space.sample()), episodes, eval_seed_base)


def summarise(runs: list[dict], tasks: list[str], labels: list[str], randoms: dict[str, float]) -> dict:
    table: dict[str, dict[str, dict[str, float]]] = {}
    for label in labels:
        table[label] = {}
        for name in tasks:
            returns = [r["ret"] for r in runs if r["task"] == name and r["candidate"] == label]
            mean, half = interval95(returns)
            table[label][name] = dict(
                mean=mean,
                ci95=half if np.isfinite(half) else 0.0,
                worst=float(min(returns)),
                cpu_s=float(
                    np.mean([r["cpu_s"] for r in runs if r["task"] == name and r["candidate"] == label])
                ),
            )
    for name in tasks:
        best = max(table[label][name]["mean"] for label in labels)
        span = best - randoms[name]
        for label in labels:
            cell = table[label][name]
            cell["share"] = 1.0 if span <= 0 else (cell["mean"] - randoms[name]) / span
    for label in labels:
        table[label]["mean share"] = {"share": float(np.mean([table[label][n]["share"] for n in tasks]))}
    return table


def report(record: dict) -> str:
    tasks, labels, table = record["tasks"], record["candidates"], record["table"]
    lines = [
        f"# HFQL's defaults on tabular tasks ({record['phase']})",
        "",
        f"Command: `{record['command']}` ({record['minutes']:.1f} min). Training seeds {record['seeds']}; "
        f"{record['episodes']} greedy episodes on env seeds {record['eval_seed_base']}+; ± is the 95 % t "
        "interval over the seeds. Each candidate is `HFQL(env, seed=seed)` with only its own settings "
        "on top of the defaults; budgets and envs are `tabular.py`'s. *Share*: of the way from a random "
        "policy to the best candidate's mean on that task.",
        "",
        "| candidate | " + " | ".join(f"{n} ({record['steps'][n]:,})" for n in tasks) + " | mean share |",
        "|---|" + "---|" * (len(tasks) + 1),
    ]
    for label in labels:
        cells = [
            f"{table[label][n]['mean']:.3f} ± {table[label][n]['ci95']:.3f} (worst {table[label][n]['worst']:.3f}; "
            f"{100 * table[label][n]['share']:.0f} %)"
            for n in tasks
        ]
        chosen = " **chosen**" if label == record.get("chosen") else ""
        lines.append(
            f"| {label}{chosen} | "
            + " | ".join(cells)
            + f" | {100 * table[label]['mean share']['share']:.0f} % |"
        )
    lines += [
        "",
        "Random policy: " + ", ".join(f"{n} {record['randoms'][n]:.3f}" for n in tasks) + ".",
        "",
        "Settings per candidate: "
        + "; ".join(f"{label}: `{CANDIDATES_AND_DEFAULTS[label]}`" for label in labels)
        + ".",
    ]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--phase", choices=("tune", "report"), default="tune")
    parser.add_argument("--candidates", default=";".join(CANDIDATES), help="';'-separated names")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--quick", action="store_true", help="tiny budgets, 1 seed, 3 episodes")
    parser.add_argument("--out-dir", type=pathlib.Path, default=RESULTS)
    args = parser.parse_args(argv)
    labels = [c.strip() for c in args.candidates.split(";")]
    unknown = [c for c in labels if c not in CANDIDATES]
    if unknown:
        parser.error(f"unknown candidates {unknown}; choose among {list(CANDIDATES)}")
    if args.phase == "report":
        labels.append(DEFAULTS)
    seeds = TUNING_SEEDS if args.phase == "tune" else SEEDS
    eval_seed_base = TUNING_EVAL_SEED_BASE if args.phase == "tune" else EVAL_SEED_BASE
    if args.quick:
        seeds = seeds[:1]
    episodes = 3 if args.quick else EVAL_EPISODES
    steps = {name: 300 if args.quick else task.steps for name, task in TASKS.items()}
    tasks = list(TASKS)
    jobs = [
        (name, label, seed, steps[name], episodes, eval_seed_base)
        for name in tasks
        for label in labels
        for seed in seeds
    ]
    tic = time.perf_counter()
    runs = run_jobs(
        run_job,
        jobs,
        args.workers,
        describe=lambda r: (
            f"{r['task']} {r['candidate']} seed {r['seed']}: {r['ret']:.3f} ({r['cpu_s']:.1f} CPU s)"
        ),
    )
    randoms = {name: random_return(name, episodes, eval_seed_base) for name in tasks}
    table = summarise(runs, tasks, labels, randoms)
    record = dict(
        phase=args.phase,
        command=command_line("tabular_defaults.py", sys.argv[1:] if argv is None else argv),
        arguments=arguments_record(args),
        minutes=(time.perf_counter() - tic) / 60,
        seeds=list(seeds),
        eval_seed_base=eval_seed_base,
        episodes=episodes,
        steps=steps,
        tasks=tasks,
        candidates=labels,
        randoms=randoms,
        table=table,
        runs=sorted(runs, key=lambda r: (r["task"], r["candidate"], r["seed"])),
    )
    if args.phase == "tune":
        record["chosen"] = max(labels, key=lambda label: table[label]["mean share"]["share"])
    stem = f"tabular_defaults_{args.phase}" + ("_quick" if args.quick else "")
    args.out_dir.mkdir(parents=True, exist_ok=True)
    (args.out_dir / f"{stem}.json").write_text(json.dumps(record, indent=1) + "\n")
    (args.out_dir / f"{stem}.md").write_text(report(record))
    print(report(record))
    return record


if __name__ == "__main__":
    main()
