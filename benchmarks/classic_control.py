"""HFQL with its defaults and with tuned settings against SB3's DQN / SAC on six classic control tasks.

Run (the committed results; the baselines take about two hours of CPU, HFQL minutes):

    .venv/bin/python benchmarks/classic_control.py --workers 2

The committed file was made in parts (each part's command is in the JSON's meta): the baselines
one task at a time with ``--configs baseline --merge``, HFQL with ``--configs default,tuned``,
and the parts joined with ``--combine <other run's classic_control.json>``. Training times are
CPU seconds of one process, so parts run at different loads compare.

CI smoke (tiny budgets, one seed; writes ``classic_control_quick*``, never the committed files):

    .venv/bin/python benchmarks/classic_control.py --quick

For each task and each of three configurations, ``--seeds`` training seeds starting at
``--seed-offset`` (100 by default: never used by any tuning), each evaluated greedily every
``budget / 20`` env steps on 10 held-out episodes and at the end on 50 (env seeds 1000, 1001, ...,
never used in training):

- ``default``: ``HFQL(env_id)``, no settings at all, at the RL Zoo's budget for the task;
- ``tuned``: the settings shipped in ``sb3_hfql/hyperparams/hfql.yml`` (found with
  ``sb3-hfql-zoo -optimize``), at their ``n_timesteps`` (the zoo's budget or less; LunarLander up to 1M);
  for a task without a shipped section, the rejected one in ``results/tuning/not_shipped.yml``
  (labelled "tuned, not shipped");
- ``baseline``: SB3's DQN (Discrete actions) or SAC (Box actions) with the zoo's tuned settings,
  read from the installed rl_zoo3 package, at the zoo's budget.

The shipping rule: a tuned section belongs in hfql.yml only if its mean final return on these
seeds beats the defaults'; the table's *ships?* column says whether it does, and the report marks
a shipped section that loses as a broken rule (also printed on stderr); with ``--tuned-file`` the
candidate's sections are judged as candidates ("would ship" or not). ``--report-only`` rewrites
the report from the stored JSON.

A random policy is scored on the same 50 final episodes. Output: ``classic_control.md`` (tables and
goals), ``classic_control.json`` (every run) and ``classic_control_<env>.png`` (learning curves).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
from harness import (
    command_line,
    interval95,
    median_or_none,
    plot_curves,
    run,
    run_jobs,
)
from tasks import (
    FINAL_EPISODES,
    OUT_DIR,
    TARGETS,
    TUNED_FILE_VARIABLE,
    from_candidate_file,
    random_score,
    task_for,
    tuned_section,
)

from sb3_hfql.hyperparams import tuned_hyperparameters

CONFIGS = ("default", "tuned", "baseline")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--envs", default="all", help=f"comma-separated of {list(TARGETS)}, or all")
    parser.add_argument("--configs", default=",".join(CONFIGS), help=f"comma-separated of {list(CONFIGS)}")
    parser.add_argument("--seeds", type=int, default=5, help="training seeds per task and configuration")
    parser.add_argument("--seed-offset", type=int, default=100, help="first training seed")
    parser.add_argument("--workers", type=int, default=2, help="worker processes (1: this process)")
    parser.add_argument("--quick", action="store_true", help="CI smoke: tiny budgets, one seed")
    parser.add_argument(
        "--merge",
        action="store_true",
        help="rerun these (task, configuration, seed) runs, keep the JSON's others",
    )
    parser.add_argument("--out-dir", type=Path, default=OUT_DIR)
    parser.add_argument(
        "--report-only", action="store_true", help="run nothing: rewrite the report from --out-dir's JSON"
    )
    parser.add_argument(
        "--tuned-file",
        type=Path,
        default=None,
        help="a zoo-format file of candidate sections for the tuned configuration (checked before hfql.yml)",
    )
    parser.add_argument(
        "--combine",
        type=Path,
        default=None,
        metavar="JSON",
        help="run nothing: merge the cells of another run's classic_control.json into --out-dir's",
    )
    args = parser.parse_args(argv)
    if args.quick and args.seeds == 5:
        args.seeds = 1
    return args


def select(spec: str, known: tuple[str, ...] | list[str], what: str) -> list[str]:
    chosen = list(known) if spec == "all" else [item.strip() for item in spec.split(",") if item.strip()]
    unknown = [item for item in chosen if item not in known]
    if unknown:
        raise SystemExit(f"unknown {what} {unknown}; expected some of {list(known)} or 'all'")
    return chosen


def run_job(job: tuple[str, str, int, bool]) -> dict[str, Any]:
    """One (task, configuration, seed) training run; picklable for the worker processes."""
    name, config, seed, quick = job
    task, budgets, settings = task_for(name, quick)
    if config not in settings:
        raise SystemExit(f"{TARGETS[name].env_id} has no tuned settings in sb3_hfql/hyperparams/hfql.yml")
    algo = "hfql" if config in ("default", "tuned") else TARGETS[name].baseline
    params = dict(settings[config])
    if "env_wrapper" in params:  # the tuned section's observation wrapper (e.g. Pendulum's angle)
        task = replace(task, env_wrapper=params.pop("env_wrapper"))
    # CPU seconds of this one-thread process: its wall-clock on a dedicated core, whatever else the
    # shared machine runs, so runs made at different times compare fairly.
    result = run(task, algo, seed, hyperparams=params, budget=budgets[config], clock=time.process_time)
    return dict(result, config=config)


def ships(name: str) -> bool:
    """Whether hfql.yml ships a tuned section for the task."""
    try:
        tuned_hyperparameters(TARGETS[name].env_id)
    except KeyError:
        return False
    return True


def tuned_label(name: str) -> str:
    """What the tuned rows of a task ran: hfql.yml's section, a --tuned-file candidate or the rejected one."""
    if from_candidate_file(TARGETS[name].env_id):
        return "tuned, candidate"
    return "tuned" if ships(name) else "tuned, not shipped"


def has_tuned_settings(name: str) -> bool:
    return tuned_section(TARGETS[name].env_id) is not None


def shipping_verdict(name: str, cells: dict[str, dict]) -> dict[str, Any] | None:
    """The shipping rule for one task: does the tuned section beat the defaults on the mean?"""
    tuned, default = cells.get("tuned"), cells.get("default")
    if tuned is None or default is None:
        return None
    candidate = from_candidate_file(TARGETS[name].env_id)  # a --tuned-file section, not hfql.yml's
    shipped = ships(name) and not candidate
    difference = tuned["final_mean"] - default["final_mean"]
    same = tuned["per_seed"] == default["per_seed"] and tuned["seeds"] == default["seeds"]
    beats = difference > 0
    if same:
        short = "tie: identical on every seed"
    else:
        short = f"{'yes' if beats else 'no'}: {difference:+.1f}"
    # A section identical to the defaults on every seed only pins their values: shipping it is harmless.
    broken = shipped and not beats and not same
    if candidate:
        kept = "candidate: " + ("would ship" if beats or same else "would not ship")
    else:
        kept = "shipped" if shipped else "not shipped"
    text = (
        f"{TARGETS[name].env_id}: tuned {_ci(tuned)} (worst seed {tuned['worst']:.1f}) vs defaults "
        f"{_ci(default)} (worst seed {default['worst']:.1f}): "
        + (
            "identical on every seed"
            if same
            else f"{'beats' if beats else 'loses to'} the defaults by {abs(difference):.1f}"
        )
        + f"; {kept}"
    )
    return dict(short=f"{short} ({kept})", text=text, broken=broken, shipped=shipped, beats=beats, same=same)


# ---------------------------------------------------------------------------------------------
# Summary and report
# ---------------------------------------------------------------------------------------------
def summarise(results: list[dict], randoms: dict[str, float]) -> dict[str, dict[str, dict]]:
    summary: dict[str, dict[str, dict]] = {}
    for name, target in TARGETS.items():
        for config in CONFIGS:
            runs = sorted(
                (r for r in results if r["task"] == name and r["config"] == config), key=lambda r: r["seed"]
            )
            if not runs:
                continue
            mean, half = interval95([r["final_return"] for r in runs])
            random = randoms.get(name, math.nan)
            summary.setdefault(name, {})[config] = dict(
                seeds=[r["seed"] for r in runs],
                budget=runs[0]["budget"],
                final_mean=mean,
                final_ci95=half,
                per_seed=[r["final_return"] for r in runs],
                worst=float(min(r["final_return"] for r in runs)),
                share_of_zoo=(mean - random) / (target.zoo_score - random),
                reached=sum(r["steps_to_threshold"] is not None for r in runs),
                median_steps_to_threshold=median_or_none([r["steps_to_threshold"] for r in runs]),
                median_seconds_to_threshold=median_or_none([r["seconds_to_threshold"] for r in runs]),
                mean_train_seconds=float(np.mean([r["train_seconds"] for r in runs])),
                rules=None if runs[0]["n_rules"] is None else int(max(r["n_rules"] for r in runs)),
                parameters=int(max(r["parameters"] for r in runs)),
            )
    return summary


def goals(summary: dict, randoms: dict[str, float]) -> list[dict[str, Any]]:
    out = []
    for name, target in TARGETS.items():
        cells = summary.get(name, {})
        if "tuned" not in cells and "default" in cells and not has_tuned_settings(name):
            out.append(
                dict(
                    goal=f"{target.env_id}: tuned HFQL >= {target.goal:g}, in less wall-clock than "
                    f"{target.baseline.upper()}",
                    met=False,
                    numbers="no tuned settings in sb3_hfql/hyperparams/hfql.yml: not measured",
                )
            )
        if "tuned" in cells:
            tuned, base = cells["tuned"], cells.get("baseline")
            reached = tuned["final_mean"] >= target.goal
            seconds = tuned["median_seconds_to_threshold"]
            base_seconds = None
            if base is not None:
                base_seconds = base["median_seconds_to_threshold"] or base["mean_train_seconds"]
            faster = seconds is not None and base_seconds is not None and seconds < base_seconds
            out.append(
                dict(
                    goal=f"{target.env_id}: tuned HFQL >= {target.goal:g}, in less wall-clock than "
                    f"{target.baseline.upper()}",
                    met=bool(reached and faster),
                    numbers=f"tuned final {_ci(tuned)} at {tuned['budget']:,} steps; threshold at "
                    f"{_secs(seconds)} (median, {tuned['reached']}/{len(tuned['seeds'])} seeds) against "
                    f"{target.baseline.upper()}'s {_secs(base_seconds)}"
                    + (
                        ""
                        if base is None or base["median_seconds_to_threshold"]
                        else " (its whole training: not reached)"
                    ),
                )
            )
        shipped_config = "tuned" if ships(name) and "tuned" in cells else "default"
        if shipped_config in cells:
            cell = cells[shipped_config]
            span = target.zoo_score - randoms.get(name, math.nan)
            gap = cell["final_mean"] - cell["worst"]
            out.append(
                dict(
                    goal=f"{target.env_id}: the shipped settings' worst seed within 10 % of the random->zoo "
                    f"span ({0.1 * span:.1f}) of their mean",
                    met=bool(gap <= 0.1 * span),
                    numbers=f"{shipped_config} mean {cell['final_mean']:.1f}, worst seed {cell['worst']:.1f}: "
                    f"{gap:.1f} below, {100 * gap / span:.0f} % of the span",
                )
            )
            base = cells.get("baseline")
            if base is not None:
                ratio = cell["mean_train_seconds"] / base["mean_train_seconds"]
                out.append(
                    dict(
                        goal=f"{target.env_id}: HFQL's training CPU time <= 1/10 of "
                        f"{target.baseline.upper()}'s",
                        met=bool(ratio <= 0.1),
                        numbers=f"{shipped_config} {cell['mean_train_seconds']:.1f} s against "
                        f"{base['mean_train_seconds']:.1f} s: {ratio:.3f}",
                    )
                )
        if "default" in cells:
            default = cells["default"]
            out.append(
                dict(
                    goal=f"{target.env_id}: default HFQL >= {100 * target.default_share:.0f} % of the way from "
                    f"random ({randoms.get(name, math.nan):.1f}) to the zoo's {target.zoo_score:g}",
                    met=bool(default["share_of_zoo"] >= target.default_share),
                    numbers=f"default final {_ci(default)} at {default['budget']:,} steps: "
                    f"{100 * default['share_of_zoo']:.0f} % of the way",
                )
            )
        out += transfer_goals(name, cells, shipped_config)
    return out


def transfer_goals(name: str, cells: dict, shipped_config: str) -> list[dict[str, Any]]:
    """Issue 18's goals for one task: the shipped settings' return, the defaults' share."""
    target, out = TARGETS[name], []
    if shipped_config in cells:
        cell = cells[shipped_config]
        value = cell["worst"] if target.every_seed else cell["final_mean"]
        out.append(
            dict(
                goal=f"issue 18: {target.env_id}: the shipped settings ({shipped_config}) >= "
                f"{target.transfer_goal:g}" + (" on every seed" if target.every_seed else ""),
                met=bool(value >= target.transfer_goal),
                numbers=f"{_ci(cell)}, worst seed {cell['worst']:.1f}, at {cell['budget']:,} steps",
            )
        )
    if "default" in cells:
        default = cells["default"]
        out.append(
            dict(
                goal=f"issue 18: {target.env_id}: default HFQL >= {100 * target.transfer_default_share:.0f} % "
                "of the way from random to the zoo's score",
                met=bool(default["share_of_zoo"] >= target.transfer_default_share),
                numbers=f"{100 * default['share_of_zoo']:.0f} % of the way",
            )
        )
    return out


def _ci(cell: dict) -> str:
    return f"{cell['final_mean']:.1f} ± {cell['final_ci95']:.1f}"


def _secs(value: float | None) -> str:
    return "not reached" if value is None else f"{value:.1f} s"


def write_reports(out_dir: Path, stem: str, results: list[dict], randoms: dict, meta: dict) -> dict:
    summary = summarise(results, randoms)
    goal_list = goals(summary, randoms)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / f"{stem}.json").write_text(
        json.dumps(
            dict(meta=meta, randoms=randoms, summary=summary, goals=goal_list, runs=results),
            indent=1,
            default=repr,
        )
    )
    lines = [
        "# HFQL on classic control: defaults, tuned, and SB3's DQN / SAC",
        "",
        f"Regenerate: `{meta['command']}` ({meta['wall_clock_minutes']:.1f} min on {meta['machine']}). "
        f"Training seeds {meta['seeds']}; evaluation on held-out env seeds 1000+ ({FINAL_EPISODES} final "
        "episodes, 10 per periodic evaluation every budget / 20 steps). ± is the 95 % t interval over seeds.",
        *[
            f"Then rerun with `{r['command']}` ({r['wall_clock_minutes']:.1f} min): {', '.join(r['cells'])}."
            for r in meta.get("reruns", [])
        ],
        *(
            [
                f"This report (with its *worst seed* and *ships?* columns) was rewritten from the JSON by `{meta['rewritten']}`."
            ]
            if "rewritten" in meta
            else []
        ),
        "",
        "*Share* is the final return's share of the way from a random policy (measured here) to the RL "
        "Zoo's published score. *Steps / time to threshold*: the first periodic evaluation at or above the "
        "tuned goal (median over seeds, unreached counting as infinite). Times are training CPU seconds of "
        "the one-thread worker process (evaluations excluded): the wall-clock it takes on a dedicated "
        "core, measured so on a shared machine. Rules: the largest rule base over the seeds.",
        "",
        "*Worst seed*: the lowest final return over the seeds. *Ships?*: whether the tuned section beats the "
        "defaults on the mean final return over these seeds, the rule for entering sb3_hfql/hyperparams/hfql.yml.",
        "",
        "| task | config | budget | final return | worst seed | ships? | share | threshold | steps to it | time to it | train time | rules / params |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    verdicts = {name: shipping_verdict(name, summary.get(name, {})) for name in TARGETS}
    for name, target in TARGETS.items():
        for config, cell in summary.get(name, {}).items():
            label = config if config != "baseline" else f"{target.baseline.upper()} (zoo)"
            if config == "tuned":
                label = tuned_label(name)
            verdict = verdicts[name]
            shipping = verdict["short"] if config == "tuned" and verdict is not None else ""
            steps = cell["median_steps_to_threshold"]
            size = (
                f"{cell['rules']:,} rules" if cell["rules"] is not None else f"{cell['parameters']:,} params"
            )
            lines.append(
                f"| {target.env_id} | {label} | {cell['budget']:,} | {_ci(cell)} | {cell['worst']:.1f} | {shipping} "
                f"| {100 * cell['share_of_zoo']:.0f} % "
                f"| {target.goal:g} | {'not reached' if steps is None else f'{steps:,.0f}'} "
                f"({cell['reached']}/{len(cell['seeds'])}) | {_secs(cell['median_seconds_to_threshold'])} "
                f"| {cell['mean_train_seconds']:.1f} s | {size} |"
            )
    lines += ["", "## The shipping rule", ""]
    lines += [
        "A tuned section enters sb3_hfql/hyperparams/hfql.yml only if it beats the defaults on these seeds; "
        "otherwise the task keeps the defaults (the rejected sections: `benchmarks/results/tuning/not_shipped.yml`).",
        "",
    ]
    for verdict in verdicts.values():
        if verdict is not None:
            flag = (
                "**RULE BROKEN** (a shipped section loses: remove it from hfql.yml)"
                if verdict["broken"]
                else "ok"
            )
            lines.append(f"- {flag}: {verdict['text']}.")
            if verdict["broken"]:
                print(f"shipping rule broken: {verdict['text']}", file=sys.stderr)
    lines += ["", "## Goals", ""]
    lines += [f"- **{'MET' if g['met'] else 'NOT MET'}**: {g['goal']}. {g['numbers']}." for g in goal_list]
    lines += ["", "## References", ""]
    for name, target in TARGETS.items():
        lines.append(
            f"- {target.env_id}: random policy {randoms.get(name, math.nan):.1f} (measured); RL Zoo "
            f"{target.zoo_score:g} ({target.zoo_note}); tuned goal {target.goal:g}."
        )
    lines += ["", "## Settings", ""]
    for name in summary:
        _, budgets, settings = task_for(name, meta.get("quick", False))
        for config in ("tuned", "baseline"):
            if config in summary[name] and config in settings:
                text = ", ".join(f"{k}={v}" for k, v in settings[config].items()) or "defaults"
                label = tuned_label(name) if config == "tuned" else config
                lines.append(f"- {TARGETS[name].env_id} {label}: `{text}` ({budgets[config]:,} steps)")
    (out_dir / f"{stem}.md").write_text("\n".join(lines).rstrip() + "\n")
    for name in summary:
        task, _, _ = task_for(name, meta.get("quick", False))
        plot_curves(str(out_dir / f"{stem}_{name}.png"), task, results, CONFIGS, key="config")
    return dict(summary=summary, goals=goal_list)


def run_key(result: dict) -> tuple[str, str, int]:
    return result["task"], result["config"], int(result["seed"])


def with_runs_replaced(stored: list[dict], fresh: list[dict]) -> list[dict]:
    """``stored`` with each run that ``fresh`` holds too (same task, configuration and seed)
    replaced by the fresh one: a cell can be rerun whole, or given more seeds."""
    keys = {run_key(r) for r in fresh}
    return [r for r in stored if run_key(r) not in keys] + fresh


def cells_of(results: list[dict]) -> list[str]:
    """What a run made, for the report's list of commands: "task config (seeds ...)"."""
    seeds: dict[tuple[str, str], list[int]] = {}
    for task, config, seed in sorted(run_key(r) for r in results):
        seeds.setdefault((task, config), []).append(seed)
    return [f"{task} {config} (seeds {', '.join(map(str, s))})" for (task, config), s in seeds.items()]


def combine(args: argparse.Namespace, stem: str) -> dict:
    """The runs of ``args.combine`` (another invocation's JSON, e.g. the baselines run apart) over the
    stored file's: each (task, configuration, seed) run comes from the later of the two."""
    other = json.loads(args.combine.read_text())
    stored_path = args.out_dir / f"{stem}.json"
    stored = json.loads(stored_path.read_text()) if stored_path.exists() else None
    if stored is None:
        return write_reports(args.out_dir, stem, other["runs"], other["randoms"], other["meta"])
    runs = with_runs_replaced(stored["runs"], other["runs"])
    part = {key: value for key, value in other["meta"].items() if key != "reruns"}
    part["cells"] = cells_of(other["runs"])
    # the other run's own reruns follow it, so every command that made a cell is listed
    reruns = [*stored["meta"].get("reruns", []), part, *other["meta"].get("reruns", [])]
    meta = dict(stored["meta"], reruns=reruns)
    return write_reports(args.out_dir, stem, runs, {**stored["randoms"], **other["randoms"]}, meta)


def main(argv: list[str] | None = None) -> dict:
    args = parse_args(argv)
    started = time.perf_counter()
    stem = "classic_control_quick" if args.quick else "classic_control"
    if args.tuned_file is not None:
        if not args.tuned_file.is_file():
            raise SystemExit(f"--tuned-file {args.tuned_file}: no such file")
        os.environ[TUNED_FILE_VARIABLE] = str(args.tuned_file.resolve())
    if args.combine is not None:
        return combine(args, stem)
    if args.report_only:
        stored = json.loads((args.out_dir / f"{stem}.json").read_text())
        meta = dict(stored["meta"], rewritten="python benchmarks/classic_control.py --report-only")
        return write_reports(args.out_dir, stem, stored["runs"], stored["randoms"], meta)
    names = select(args.envs, list(TARGETS), "task(s)")
    configs = select(args.configs, CONFIGS, "configuration(s)")
    seeds = list(range(args.seed_offset, args.seed_offset + args.seeds))
    untuned = [name for name in names if "tuned" in configs and not has_tuned_settings(name)]
    if untuned:  # reported as "not measured" among the goals
        print(f"no tuned settings in hfql.yml for {untuned}: their tuned runs are skipped", file=sys.stderr)
    jobs = [
        (name, config, seed, args.quick)
        for name in names
        for config in configs
        for seed in seeds
        if not (config == "tuned" and name in untuned)
    ]
    jobs.sort(key=lambda job: (job[1] != "baseline", job[0]))  # the slow baselines first
    randoms = {name: random_score(name, args.quick) for name in names}
    print(f"{len(jobs)} runs on {args.workers} worker(s)", file=sys.stderr)
    results = run_jobs(run_job, jobs, args.workers, describe=lambda r: f"{r['config']:>8} " + _describe(r))
    meta = dict(
        command=command_line("classic_control.py", sys.argv[1:] if argv is None else argv),
        seeds=seeds,
        quick=args.quick,
        workers=args.workers,
        wall_clock_minutes=(time.perf_counter() - started) / 60,
        machine=f"{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, torch threads 1",
    )
    stored_path = args.out_dir / f"{stem}.json"
    if args.merge and stored_path.exists():  # the first --merge of a fresh folder starts the file
        stored = json.loads(stored_path.read_text())
        rerun = dict(
            command=meta["command"], wall_clock_minutes=meta["wall_clock_minutes"], cells=cells_of(results)
        )
        results = with_runs_replaced(stored["runs"], results)
        randoms = {**stored["randoms"], **randoms}
        meta = dict(stored["meta"], reruns=[*stored["meta"].get("reruns", []), rerun])
    return write_reports(args.out_dir, stem, results, randoms, meta)


def _describe(result: dict) -> str:
    return (
        f"{result['task']:>21} seed {result['seed']}: final {result['final_return']:.1f}, threshold at "
        f"{result['steps_to_threshold']} steps, {result['train_seconds']:.1f} s"
    )


if __name__ == "__main__":
    main()
