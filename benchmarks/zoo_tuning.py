"""Tune HFQL on a task with RL Baselines3 Zoo's own Optuna search, as a user would tune theirs.

Run (what the tuned entries of sb3_hfql/hyperparams/hfql.yml came from; the study is kept in a
journal file, so a run can be resumed or shared between machines):

    .venv/bin/python benchmarks/zoo_tuning.py --env CartPole-v1 --trials 60 --jobs 2

It calls ``sb3-hfql-zoo -optimize`` (the zoo's ``train()`` with the ``hfql`` sampler of
``sb3_hfql.zoo.sample_hfql_params``) with a small zoo-format file holding this script's base
section for the task (its budget, and any fixed setting such as an observation wrapper), then
writes ``results/tuning/zoo_<env>.md`` with the best trials as HFQL arguments. Each trial is
scored by sb3_hfql.zoo's objective: the median, over ``--trial-seeds`` (default 3) training seeds
0, 1, ..., of the mean return on ``--eval-episodes`` (default 20) greedy episodes on held-out env
seeds 500+. The training seeds the reported results use (classic_control.py: 100 and up, scored on
env seeds 1000+) are never tuned on. ``--recheck K`` retrains the K best trials on tuning seeds
0-4, scored on 50 episodes of env seeds 500+. ``--quick`` runs 2 trials of 1,000 steps (3 seeds,
11 episodes: the CI smoke) into a temporary folder (or --out-dir). ``--env-wrapper`` replaces the
base section's observation wrapper (``none`` drops it); ``--levers replay,step_size_decay`` lets the
sampler also try those learner levers (``sb3_hfql.zoo.SAMPLED_LEVERS``); ``--enqueue-shipped`` makes
hfql.yml's section the study's first trial, so the search starts from what ships. ``--recheck`` also scores
the base section alone (the defaults, with its wrapper) and the section hfql.yml ships now, and
writes the best row as ``zoo_<env>_rechecked.yml``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import yaml

from sb3_hfql import zoo

RESULTS = Path(__file__).resolve().parent / "results" / "tuning"

# Tasks whose many inputs make large uniform grids impossible: the sampler tries grown rule bases only.
GROWN_ONLY = {"Acrobot-v1", "LunarLander-v3"}

# Tasks with Box actions: the only ones the sampler's action_centres lever applies to.
BOX_ACTIONS = {"MountainCarContinuous-v0", "Pendulum-v1"}

ANGLES = "sb3_hfql.wrappers.AngleObservation"

# The zoo-format section each trial starts from; the sampler's values override it.
BASE: dict[str, dict] = {
    "CartPole-v1": {"n_timesteps": 50_000},
    "Acrobot-v1": {"n_timesteps": 100_000},
    "MountainCar-v0": {"n_timesteps": 120_000},
    "MountainCarContinuous-v0": {"n_timesteps": 50_000},
    "Pendulum-v1": {"n_timesteps": 20_000, "env_wrapper": ANGLES},
    "LunarLander-v3": {"n_timesteps": 300_000},
}


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--env", required=True, choices=sorted(BASE))
    parser.add_argument("--trials", type=int, default=60, help="trials in all (the zoo's --max-total-trials)")
    parser.add_argument("--jobs", type=int, default=2, help="trials in parallel (the zoo's --n-jobs)")
    parser.add_argument("--n-timesteps", type=int, default=None, help="override the base budget")
    parser.add_argument(
        "--env-wrapper",
        default=None,
        help="override the base section's env_wrapper (a wrapper of sb3_hfql.wrappers, e.g. "
        "sb3_hfql.wrappers.AngleObservation; 'none' drops it)",
    )
    parser.add_argument(
        "--eval-episodes",
        type=int,
        default=zoo.DEFAULT_EVAL_EPISODES,
        help="held-out episodes per training seed of a trial (more than 10)",
    )
    parser.add_argument(
        "--trial-seeds",
        type=int,
        default=zoo.DEFAULT_TRIAL_SEEDS,
        help="training seeds per trial; the trial's value is their median",
    )
    parser.add_argument(
        "--levers",
        default="",
        help="learner levers the sampler also tries, comma-separated (some of "
        f"{', '.join(zoo.SAMPLED_LEVERS)}; action_centres on Box actions only); none by default",
    )
    parser.add_argument(
        "--enqueue-shipped",
        action="store_true",
        help="make hfql.yml's section for the task the study's first trial (the search starts from it)",
    )
    parser.add_argument("--n-evaluations", type=int, default=4, help="evaluations per trial (for pruning)")
    parser.add_argument(
        "--quick",
        action="store_true",
        help="2 trials of 1,000 steps (into a temporary folder unless --out-dir is given)",
    )
    parser.add_argument("--out-dir", type=Path, default=RESULTS)
    parser.add_argument(
        "--report-only", action="store_true", help="run no search: rewrite the report from the stored study"
    )
    parser.add_argument(
        "--recheck",
        type=int,
        default=0,
        metavar="K",
        help="run no search: retrain the study's K best trials on tuning seeds 0-4 and rank them",
    )
    args = parser.parse_args(argv)
    try:
        levers = zoo.sampled_levers(args.levers)
    except ValueError as error:
        parser.error(f"--levers: {error}")
    if "action_centres" in levers and args.env not in BOX_ACTIONS:
        parser.error(
            f"--levers: action_centres is for Box actions ({', '.join(sorted(BOX_ACTIONS))}), not {args.env}"
        )
    return args


def recheck(args: argparse.Namespace) -> list[dict]:
    """The K best trials of the stored study, each retrained on the tuning seeds 0-4 (never the
    reporting seeds 100+ of classic_control.py) at the base budget and scored on 50 held-out
    episodes of env seeds 500+ (the reporting runs evaluate on env seeds 1000+)."""
    from harness import interval95, run
    from tasks import TARGETS, task_for

    from sb3_hfql.hyperparams import tuned_hyperparameters

    name = args.env.replace("/", "-")
    stored = json.loads((args.out_dir / f"zoo_{name}.json").read_text())
    target = next(key for key, t in TARGETS.items() if t.env_id == args.env)
    task, _, _ = task_for(target, quick=False)
    wrapper = stored["section"].get("env_wrapper")
    if wrapper is not None:
        task = replace(task, env_wrapper=wrapper)
    budget = int(float(stored["section"]["n_timesteps"]))
    rows = []
    # The K best trials, the base section alone (HFQL's defaults with its wrapper, if any), and the
    # section hfql.yml ships now (which a candidate must beat on these seeds to replace it).
    candidates = [*stored["trials"][: args.recheck], dict(trial="base", value=None, hfql={})]
    tasks = {"base": task}
    try:
        shipped = tuned_hyperparameters(args.env, with_run_keys=True)
    except KeyError:
        shipped = None
    if shipped is not None:
        candidates.append(dict(trial="shipped", value=None, hfql=tuned_hyperparameters(args.env)))
        tasks["shipped"] = replace(task, env_wrapper=shipped.get("env_wrapper"))
    for trial in candidates:
        finals = [
            run(
                tasks.get(trial["trial"], task),
                "hfql",
                seed,
                hyperparams=dict(trial["hfql"]),
                budget=budget,
                clock=time.process_time,
                eval_seed_base=zoo.TUNING_EVAL_SEED_BASE,
            )["final_return"]
            for seed in range(5)
        ]
        mean, half = interval95(finals)
        rows.append(
            dict(
                trial=trial["trial"],
                zoo_value=trial["value"],
                hfql=trial["hfql"],
                finals=finals,
                mean=mean,
                ci=half,
            )
        )
        print(f"trial {trial['trial']}: {mean:.1f} ± {half:.1f} {finals}", file=sys.stderr)
    rows.sort(key=lambda r: -r["mean"])
    lines = [
        f"# The best zoo trials on {args.env}, retrained on tuning seeds 0-4",
        "",
        f"Command: `python benchmarks/zoo_tuning.py --env {args.env} --recheck {args.recheck}"
        + (f" --out-dir {_relative(args.out_dir)}" if args.out_dir.resolve() != RESULTS.resolve() else "")
        + "`. Each trial of "
        f"`zoo_{name}.md` retrained with seeds 0-4 at {budget:,} steps, final return on 50 held-out episodes "
        f"(env seeds {zoo.TUNING_EVAL_SEED_BASE}+), ± the 95 % t interval over seeds. The first row is a "
        f"candidate for hfql.yml (written to `zoo_{name}_rechecked.yml`): it ships only if it beats the "
        "defaults on the reporting seeds 100-104 (classic_control.py's ships? column). The row *base* is "
        "the base section alone: HFQL's defaults, with the section's wrapper if it has one; the row *shipped* "
        "is hfql.yml's section for the task now, at the same budget (a candidate replaces it only if it "
        "ranks above it here).",
        "",
        "| trial | zoo value | mean final return (seeds 0-4) | per seed |",
        "|---|---|---|---|",
        *[
            f"| {r['trial']} | {'-' if r['zoo_value'] is None else format(r['zoo_value'], '.1f')} | "
            f"{r['mean']:.1f} ± {r['ci']:.1f} | " + ", ".join(f"{v:.1f}" for v in r["finals"]) + " |"
            for r in rows
        ],
    ]
    (args.out_dir / f"zoo_{name}_recheck.md").write_text("\n".join(lines) + "\n")
    best = {args.env: shipped if rows[0]["trial"] == "shipped" else {**stored["section"], **rows[0]["hfql"]}}
    (args.out_dir / f"zoo_{name}_rechecked.yml").write_text(yaml.safe_dump(best, sort_keys=False))
    print("\n".join(lines), file=sys.stderr)
    return rows


def base_section(args: argparse.Namespace) -> dict:
    """The zoo-format section every trial starts from: BASE's, with --n-timesteps and --env-wrapper."""
    section = {"policy": "FuzzyPolicy", **BASE[args.env]}
    if args.n_timesteps is not None:
        section["n_timesteps"] = args.n_timesteps
    if args.env_wrapper is not None:
        section.pop("env_wrapper", None)
        if args.env_wrapper.lower() != "none":
            section["env_wrapper"] = args.env_wrapper
    return section


def main(argv: list[str] | None = None) -> list[dict]:
    args = parse_args(argv)
    if args.recheck:
        return recheck(args)
    if args.quick:
        args.trials, args.jobs, args.n_timesteps, args.eval_episodes, args.n_evaluations = 2, 1, 1_000, 11, 1
        args.trial_seeds = zoo.MIN_TRIAL_SEEDS
        if args.out_dir.resolve() == RESULTS.resolve():  # never over the committed studies
            args.out_dir = Path(tempfile.mkdtemp(prefix="zoo_tuning_"))
    args.out_dir.mkdir(parents=True, exist_ok=True)
    section = base_section(args)
    name = args.env.replace("/", "-")
    conf = args.out_dir / f"zoo_{name}_base.yml"
    storage = args.out_dir / f"zoo_{name}.log"
    study_name = f"hfql-{name}"
    if args.report_only:
        return report(args, storage, study_name, section, None)
    conf.write_text(yaml.safe_dump({args.env: section}))
    command = [
        "--env", args.env, "-optimize", "--conf-file", str(conf),
        "--max-total-trials", str(args.trials), "--n-jobs", str(args.jobs),
        "--eval-episodes", str(args.eval_episodes), "--n-evaluations", str(args.n_evaluations),
        zoo.TRIAL_SEEDS_FLAG, str(args.trial_seeds),
        "--sampler", "tpe", "--pruner", "median", "--n-startup-trials", str(max(args.trials // 5, 1)),
        "--storage", str(storage), "--study-name", study_name,
        "-f", str(args.out_dir / "logs"), "--no-optim-plots", "--verbose", "0",
    ]  # fmt: skip
    os.environ[zoo.LEVERS_VARIABLE] = args.levers  # the zoo's sampler reads it
    if args.enqueue_shipped:
        enqueue_shipped(args, section, storage, study_name)
    if args.env in GROWN_ONLY:  # a uniform trial the memory cap refuses would end the zoo's study
        os.environ[zoo.RULE_BASES_VARIABLE] = "grown"
    started = time.perf_counter()
    zoo.main(command)
    minutes = (time.perf_counter() - started) / 60
    return report(args, storage, study_name, section, minutes)


def enqueue_shipped(args: argparse.Namespace, section: dict, storage: Path, study_name: str) -> None:
    """Put hfql.yml's section for the task first in the study (the zoo then loads the study)."""
    import optuna

    from sb3_hfql.hyperparams import tuned_hyperparameters

    try:
        shipped = tuned_hyperparameters(args.env)
    except KeyError as error:
        raise SystemExit(f"--enqueue-shipped: {error}") from None
    if shipped.get("angle_inputs") == "auto" and section.get("env_wrapper") == ANGLES:
        shipped.pop("angle_inputs")  # the base section's wrapper learns bit for bit the same
    try:
        params = zoo.sampler_params(shipped, zoo.sampled_levers(args.levers))
    except ValueError as error:
        raise SystemExit(f"--enqueue-shipped: {args.env}'s section: {error}") from None
    journal = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(storage)))
    study = optuna.create_study(
        storage=journal, study_name=study_name, load_if_exists=True, direction="maximize"
    )
    study.enqueue_trial(params, skip_if_exists=True)


def _relative(path: Path) -> str:
    try:
        return str(path.resolve().relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def report(
    args: argparse.Namespace, storage: Path, study_name: str, section: dict, minutes: float | None
) -> list[dict]:
    """``zoo_<env>.md`` and ``.json``: the completed trials, best first, as HFQL arguments; and
    ``zoo_<env>_best.yml``: the base section with the best trial's arguments (a candidate for
    hfql.yml, to be checked on the reporting seeds: ``classic_control.py --tuned-file``)."""
    import optuna

    journal = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(storage)))
    study = optuna.load_study(study_name=study_name, storage=journal)
    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE and t.value is not None]
    done.sort(key=lambda t: -float(t.value))
    rows = [
        dict(
            trial=t.number,
            value=float(t.value),
            seed_scores=t.user_attrs.get("seed_scores"),
            hfql=zoo.convert_hfql_params(t.params),
        )
        for t in done
    ]
    counts = {state.name: sum(t.state == state for t in study.trials) for state in optuna.trial.TrialState}
    name = args.env.replace("/", "-")
    lines = [
        f"# sb3-hfql-zoo -optimize on {args.env}",
        "",
        f"Command: `python benchmarks/zoo_tuning.py --env {args.env} --trials {args.trials} --jobs {args.jobs}"
        + (f" --n-timesteps {args.n_timesteps}" if args.n_timesteps else "")
        + (f" --env-wrapper {args.env_wrapper}" if args.env_wrapper else "")
        + (f" --levers {args.levers}" if args.levers else "")
        + (" --enqueue-shipped" if args.enqueue_shipped else "")
        + f" --trial-seeds {args.trial_seeds} --eval-episodes {args.eval_episodes}"
        + (f" --out-dir {_relative(args.out_dir)}" if args.out_dir.resolve() != RESULTS.resolve() else "")
        + "` ("
        + ("report rewritten with --report-only" if minutes is None else f"{minutes:.1f} min this run")
        + f"; the study is `{storage.name}`, resumable). Base section: "
        f"`{section}`. Trials: {', '.join(f'{k.lower()} {v}' for k, v in counts.items() if v)}. Value: the "
        f"median over training seeds 0-{args.trial_seeds - 1} of the mean return on {args.eval_episodes} "
        f"held-out episodes (env seeds {zoo.TUNING_EVAL_SEED_BASE}+) after the full budget; per seed: the "
        "trial's `seed_scores`.",
        "",
        "| trial | value | per seed | HFQL arguments |",
        "|---|---|---|---|",
        *[
            f"| {r['trial']} | {r['value']:.1f} | "
            + ", ".join(f"{v:.1f}" for v in r["seed_scores"] or [])
            + f" | `{r['hfql']}` |"
            for r in rows[:15]
        ],
    ]
    (args.out_dir / f"zoo_{name}.md").write_text("\n".join(lines) + "\n")
    (args.out_dir / f"zoo_{name}.json").write_text(json.dumps(dict(section=section, trials=rows), indent=1))
    if rows:
        best = {args.env: {**section, **{k: v for k, v in rows[0]["hfql"].items()}}}
        (args.out_dir / f"zoo_{name}_best.yml").write_text(yaml.safe_dump(best, sort_keys=False))
    print("\n".join(lines), file=sys.stderr)
    return rows


if __name__ == "__main__":
    main()
