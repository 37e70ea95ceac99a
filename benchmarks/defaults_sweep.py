"""How HFQL's defaults past two inputs were chosen: candidates on the four tasks with more than two.

Run (the committed table; the chosen candidate is what ``HFQL(env_id)`` now builds):

    .venv/bin/python benchmarks/defaults_sweep.py --workers 2

Every other sweep's command heads its report (``benchmarks/results/defaults_sweep*.md``); this lists
them all, each ready for the shell, so any of them can be run again:

    .venv/bin/python benchmarks/defaults_sweep.py --list-runs

Besides the named candidates, "current <change>" is the defaults with one change and
"<prefix> <change>" a section with one (``pd``, ``ll``, ``cp``, ``ac``), the change named as the
neighbours are: "gamma 0.91", "4 replays", "600 rules", "crisp"; ", " joins several ("current
gamma 0.91, alpha 0.25"), and "alpha 0.6 to 0.05" is a step size falling linearly over training. A "<prefix> section" row is the task's hfql.yml section when the sweep runs (Pendulum-v1's
defaults_sweep_pendulum.md ran an earlier one; each results file lists the settings it ran), and
a section's neighbours train at the section's budget (its ``n_timesteps``), not the zoo's.

Each candidate is a set of HFQL arguments on top of the defaults (no per-env settings); up to
two inputs the defaults are a uniform 14 x 14 grid with lambda 0.95 traces, chosen on the
mountain cars by ``--envs MountainCar,MountainCarContinuous --seeds 5 --stem defaults_sweep_2d_grid``
(12 x 12) and then ``--seed-list 0-4,10-14 --stem defaults_sweep_2d_ten`` (14 x 14)
(before 0.3: the 7 x 7 grid and the paper's update). It trains on the tuning seeds 0 and 1 (``--seeds``) at the RL Zoo's budget for each task and is
scored on 50 held-out episodes as the share of the way from a random policy to the zoo's
published score. The episodes' env seeds are the tuning ones, 500+ (``sb3_hfql.zoo``'s
``TUNING_EVAL_SEED_BASE``); the sweeps committed before 2026-12-18 (``defaults_sweep.md``,
``defaults_sweep_2d.md``, ``defaults_sweep_angle.md``) used 1000+, the reporting runs' env seeds,
though never their training seeds; ``benchmarks/classic_control.py`` then reports the chosen defaults on training
seeds 100-104, which this sweep never used. ``--candidates 'a;b'`` runs some; ``--seed-list 0-4,10-14`` trains on those tuning seeds instead of
0 to ``--seeds`` - 1 (it refuses the reporting seeds, 100 and up); ``--quick`` is a smoke.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from harness import command_line, interval95, recorded_command, run, run_jobs, write_report
from tasks import TARGETS, random_score, task_for

from sb3_hfql.hyperparams import tuned_hyperparameters
from sb3_hfql.zoo import TUNING_EVAL_SEED_BASE

OUT_DIR = Path(__file__).resolve().parent / "results"
REPORTING_SEED_BASE = 100  # classic_control.py reports on 100-104 (and 105-109): no sweep trains on them
NO_TRACES = dict(expansion_policy="variance", trace_lambda=0.0, trace_kind="accumulating")


# A packaged section (hfql.yml's) and neighbours of it, each one change away: "<prefix> section",
# "<prefix> <change>" (run with --envs set to the section's task). A change is named by what it sets
# (neighbour_change reads the name): "<setting> <value>" or "<value> <setting>" as below, or a word.
BUDGET_KEY = "n_timesteps"  # a candidate's own budget (a section's neighbours train at the section's)
VALUE_AFTER: dict[str, str] = {  # "gamma 0.98" -> gamma=0.98 (floats)
    "alpha": "learning_rate",
    "gamma": "gamma",
    "lambda": "trace_lambda",
    "q_init": "q_init",
    "eps end": "exploration_final_eps",
    "eps": "exploration_initial_eps",
    "explore": "exploration_fraction",
    "visits": "exploration_visits",
}
VALUE_BEFORE: dict[str, str] = {  # "600 rules" -> max_rules=600 (whole numbers)
    "rules": "max_rules",
    "samples": "min_samples",
    "actions": "action_centres",
    "replays": "replay_steps",
    "steps": BUDGET_KEY,  # "100000 steps": the budget (the CPU-time rule caps it: <= 1/10 of DQN/SAC's)
    "average steps": "q_average_steps",  # "20000 average steps": act on q averaged over about 20,000 steps
    "splits": "splits_per_episode",  # "4 splits": up to 4 rules split before each episode (the paper's: 1)
}
WORD_CHANGES: dict[str, dict[str, Any]] = {
    "variance": dict(expansion_policy="variance"),
    "td_error": dict(expansion_policy="td_error"),
    "crisp": dict(membership="crisp"),
    "fuzzy": dict(membership="triangular"),
    "step splits": dict(split_timing="step"),  # split after each update, among the rules it touched
    "action dims": dict(split_dims="action"),  # split the input the greedy action changes most along
    # CartPole only: the cart and the pole read on the ranges that end an episode (|x| <= 2.4,
    # |theta| <= 12 degrees) instead of the observation space's twice as wide; the velocities measured
    "rail bounds": dict(
        observation_bounds=([-2.4, -math.inf, -0.2095, -math.inf], [2.4, math.inf, 0.2095, math.inf])
    ),
}
REPLAY_BUFFER = 1_000  # the buffer "<k> replays" adds to a section without one (Pendulum's size)
NEIGHBOUR_CHANGES = ("lambda 0.8", "lambda 0.95", "q_init 0")  # tried on every section below
SECTION_NEIGHBOURS: dict[str, tuple[str, tuple[str, ...]]] = {
    # Pendulum's first neighbours (defaults_sweep_pendulum.md), then those of the joint search's
    # section (2026-12-23, ten tuning seeds; the section is fuzzy, so "crisp")
    "pd": (
        "Pendulum-v1",
        (
            "alpha 0.3",
            "1000 rules",
            "td_error",
            "5 actions",
            "150 rules",
            "600 rules",
            "gamma 0.93",
            "gamma 0.95",
            "alpha 0.15",
            "alpha 0.35",
            "8 replays",
            "2 replays",
            "visits 30",
            "crisp",
            # budgets past the zoo's 20k (2026-12-24; SAC's CPU time allows about 300k)
            "50000 steps",
            "100000 steps",
            "200000 steps",
        ),
    ),
    # its section came from the zoo's old objective (one unseeded evaluation per trial)
    "ll": (
        "LunarLander-v3",
        (
            "gamma 0.99",
            "gamma 0.98",
            "variance",
            "1000 rules",
            "q_init 10",
            "alpha 0.1",
            "lambda 0.9",
            "eps 0.1",
            "2 replays",
        ),
    ),
    # its section: the defaults with the variance policy (2026-12-23)
    "cp": (
        "CartPole-v1",
        (
            "eps end 0.01",
            "explore 0.2",
            "alpha 0.05",
            "alpha 0.15",
            "gamma 0.995",
            "30 samples",
            "2 replays",
            # budgets past the zoo's 50k (2026-12-24; DQN's CPU time allows about 100k)
            "75000 steps",
            "100000 steps",
            # the neighbours of the section with epsilon ending at 0.01 (2026-12-24, ten tuning seeds)
            "eps end 0.005",
            "eps end 0.02",
            "eps 0.2",
            "10 samples",
            "15 samples",
            "alpha 0.08",
            "gamma 0.98",
            "1000 rules",
            "3000 rules",
        ),
    ),
    # its section: the defaults reading the angles; the second row of names on ten tuning seeds (2026-12-23)
    "ac": (
        "Acrobot-v1",
        (
            "alpha 0.2",
            "alpha 0.05",
            "fuzzy",
            "variance",
            "10 samples",
            "50 samples",
            "gamma 0.98",
            "eps end 0.02",
            "2 replays",
            "visits 10",
            # budgets past the zoo's 100k (2026-12-24; DQN's CPU time allows about 230k)
            "150000 steps",
            "200000 steps",
            # the exploration and horizon around the section with epsilon 0.02 (2026-12-24, ten seeds)
            "eps end 0.01",
            "eps end 0.04",
            "explore 0.2",
            "explore 0.05",
            "gamma 0.995",
            "eps 0.2",
            # acting on a moving average of q (q_average_steps, 2026-12-25): a tenth, a fifth and
            # two fifths of the budget
            "10000 average steps",
            "20000 average steps",
            "40000 average steps",
        ),
    ),
}


def neighbour_change(name: str, base: dict[str, Any]) -> dict[str, Any]:
    """The settings one named change makes to ``base``: ``"gamma 0.98"``, ``"600 rules"``, ``"crisp"``,
    ``"alpha 0.6 to 0.05"`` (a step size falling linearly over training)."""
    if name in WORD_CHANGES:
        return dict(WORD_CHANGES[name])
    try:
        return _valued_change(name, base)
    except ValueError:  # a known setting with a value that is not a number
        pass
    raise SystemExit(
        f"unknown change {name!r}: name a setting and its value as {list(VALUE_AFTER)} "
        f"'<setting> <value>' or {list(VALUE_BEFORE)} '<value> <setting>', a step size falling "
        f"linearly over training as 'alpha <start> to <end>', or {list(WORD_CHANGES)}"
    )


def _valued_change(name: str, base: dict[str, Any]) -> dict[str, Any]:
    words = name.split(" ")
    if len(words) == 4 and words[0] == "alpha" and words[2] == "to":  # "alpha 0.6 to 0.05"
        return {"learning_rate": LinearRate(float(words[1]), float(words[3]))}
    head, _, last = name.rpartition(" ")
    if head in VALUE_AFTER:
        return {VALUE_AFTER[head]: float(last)}
    value, _, tail = name.partition(" ")
    if tail in VALUE_BEFORE:
        change: dict[str, Any] = {VALUE_BEFORE[tail]: int(value)}
        if tail == "replays" and not base.get("replay_buffer_size"):
            change["replay_buffer_size"] = REPLAY_BUFFER
        return change
    raise ValueError(name)


class LinearRate:
    """An SB3 learning-rate schedule from ``start`` to ``end``, linear in the progress (named in reports)."""

    def __init__(self, start: float, end: float) -> None:
        self.start, self.end = start, end

    def __call__(self, progress_remaining: float) -> float:
        return self.end + (self.start - self.end) * progress_remaining

    def __repr__(self) -> str:
        return f"linear {self.start} -> {self.end}"


def _neighbours(prefix: str, base: dict[str, Any], changes: tuple[str, ...]) -> dict[str, dict]:
    """``"<prefix> section"``: ``base``; ``"<prefix> <change>"``: ``base`` with one change."""
    neighbours = {f"{prefix} {name}": {**base, **neighbour_change(name, base)} for name in changes}
    return {f"{prefix} section": dict(base), **neighbours}


def candidate(name: str, n_dims: int) -> dict[str, Any]:
    """HFQL arguments of candidate ``name`` for ``n_dims`` inputs (the same for every task)."""
    candidates: dict[str, dict[str, Any]] = {
        # what HFQL(env_id) builds now: past two inputs crisp, grown to 500*d rules, td_error,
        # replacing traces with lambda 0.9 (sb3_hfql.config: max_rules="auto", SCALED_DEFAULTS); since
        # 2026-12-24 it reads Pendulum's and Acrobot's (cos, sin) pairs as angles (angle_inputs="detect"),
        # so their "current" rows in files from before are the six and three raw inputs
        "current": {},
        # the same rule base with the paper's variance policy and no traces (the first candidate)
        "variance, no traces": dict(expansion_policy="variance", trace_lambda=0.0, trace_kind="accumulating"),
        "td_error, no traces": dict(trace_lambda=0.0, trace_kind="accumulating"),
        "fuzzy": dict(membership="triangular"),
        # q_init past two inputs: "q0" is what the default has resolved to on Acrobot and LunarLander
        # since 2026-12-24 (sb3_hfql.initial_values), so their "current" rows in files from before
        # (defaults_sweep_wide_q0.md among them) are q_init 100, today's "q100"
        "q0": dict(q_init=0.0),
        "q100": dict(q_init=100.0),
        "q10": dict(q_init=10.0),
        "q30": dict(q_init=30.0),
        "1000d": dict(max_rules=1000 * n_dims),
        "uniform": dict(max_rules=None),  # the scaled uniform default grid (7, fewer past 4,096 rules)
        "v0.1": dict(max_rules=None, grid=7, **NO_TRACES),  # the old default: a uniform 7^d triangular grid
        # up to two inputs (run with --envs MountainCar,MountainCarContinuous): the uniform grid's
        # default before 0.3 (7 x 7, the paper's update), traces on it, and finer grids; "current"
        # was "grid 12 lambda 0.95" in defaults_sweep_2d_grid.md and defaults_sweep_2d_ten.md (the first
        # chose it) and is "grid 14 lambda 0.95" since (the second chose it)
        "7 x 7, no traces (0.2)": dict(grid=7, **NO_TRACES),
        "lambda 0.9": dict(grid=7, trace_lambda=0.9, trace_kind="accumulating"),
        "lambda 0.9 replacing": dict(grid=7, trace_lambda=0.9, trace_kind="replacing"),
        "lambda 0.5": dict(grid=7, trace_lambda=0.5, trace_kind="accumulating"),
        "grid 12 lambda 0.9": dict(grid=12, trace_lambda=0.9, trace_kind="accumulating"),
        "grid 12, no traces": dict(grid=12, **NO_TRACES),
        "grid 10 lambda 0.9": dict(grid=10, trace_lambda=0.9, trace_kind="accumulating"),
        "grid 14 lambda 0.9": dict(grid=14, trace_lambda=0.9, trace_kind="accumulating"),
        "grid 12 lambda 0.95": dict(grid=12, trace_lambda=0.95, trace_kind="accumulating"),
        "grid 12 lambda 0.9 replacing": dict(grid=12, trace_lambda=0.9, trace_kind="replacing"),
        # neighbours of 0.3's two-input default, scored on ten tuning seeds (--seed-list 0-4,10-14;
        # defaults_sweep_2d_ten.md) after its first reporting run missed the 90 % goal on MountainCar-v0
        "grid 14 lambda 0.95": dict(grid=14, trace_lambda=0.95, trace_kind="accumulating"),
        "grid 16 lambda 0.95": dict(grid=16, trace_lambda=0.95, trace_kind="accumulating"),
        "grid 12 lambda 0.97": dict(grid=12, trace_lambda=0.97, trace_kind="accumulating"),
        "grid 14 lambda 0.97": dict(grid=14, trace_lambda=0.97, trace_kind="accumulating"),
        "grid 12 lambda 0.95 alpha 0.2": dict(
            grid=12, trace_lambda=0.95, trace_kind="accumulating", learning_rate=0.2
        ),
        "grid 12 lambda 0.95 alpha 0.05": dict(
            grid=12, trace_lambda=0.95, trace_kind="accumulating", learning_rate=0.05
        ),
        # (cos, sin) pairs read as angles (run with --envs Pendulum,Acrobot: the tasks that have them)
        "angle": dict(angle_inputs="auto"),
        # fuzzy tile coding (the tilings lever; run with --envs CartPole and the angle ones with
        # --envs Acrobot): copies of the uniform grid, fuzzy (the default membership of a uniform
        # grid) or crisp (classic tile coding's cells)
        "tiled 4": dict(tilings=4),
        "tiled 4 crisp": dict(tilings=4, membership="crisp"),
        "tiled 8 crisp": dict(tilings=8, membership="crisp"),
        "angle, tiled 4": dict(angle_inputs="auto", tilings=4),
        "angle, tiled 4 crisp": dict(angle_inputs="auto", tilings=4, membership="crisp"),
        # MountainCar-v0's section until 2026-12-18 (grid 12, lambda 0.9, q_init 0; it trained 100k
        # steps) at the zoo's 120k steps, and neighbours of it (run with --envs MountainCar); the
        # "mc grid 14" row is hfql.yml's section since
        "mc section": dict(grid=12, trace_lambda=0.9, q_init=0.0),
        "mc grid 10": dict(grid=10, trace_lambda=0.9, q_init=0.0),
        "mc grid 14": dict(grid=14, trace_lambda=0.9, q_init=0.0),
        "mc lambda 0.95": dict(grid=12, trace_lambda=0.95, q_init=0.0),
        "mc alpha 0.2": dict(grid=12, trace_lambda=0.9, q_init=0.0, learning_rate=0.2),
        # neighbours of CartPole's defaults (run with --envs CartPole): the grown crisp table
        "alpha 0.2": dict(learning_rate=0.2),
        "alpha 0.05": dict(learning_rate=0.05),
        "lambda 0.95 replacing": dict(trace_lambda=0.95, trace_kind="replacing"),
        "250d": dict(max_rules=250 * n_dims),
        # exploration past the first tenth of training (the default falls to epsilon 0 there; SB3's
        # DQN keeps 0.05): screened on CartPole, the wide task nearest its goal, then on the others
        "eps end 0.02": dict(exploration_final_eps=0.02),
        "eps end 0.05": dict(exploration_final_eps=0.05),
        "explore 0.3": dict(exploration_fraction=0.3),
        "explore 0.3, eps end 0.02": dict(exploration_fraction=0.3, exploration_final_eps=0.02),
        # more neighbours of the wide defaults, screened on CartPole the same way
        "gamma 0.995": dict(gamma=0.995),
        "gamma 0.98": dict(gamma=0.98),
        "10 samples": dict(min_samples=10),
        "50 samples": dict(min_samples=50),
        "lambda 0.8 replacing": dict(trace_lambda=0.8, trace_kind="replacing"),
        # step sizes that fall with training time (SB3's learning_rate schedules), so the final
        # policy settles: alpha from a to b, linear in the progress
        "alpha 0.1 to 0.01": dict(learning_rate=LinearRate(0.1, 0.01)),
        "alpha 0.1 to 0": dict(learning_rate=LinearRate(0.1, 0.0)),
        "alpha 0.2 to 0.02": dict(learning_rate=LinearRate(0.2, 0.02)),
        # the paper's variance policy on the wide rule base, keeping its traces (the first sweep
        # tried it only without them; Pendulum-v1's section failed with td_error: defaults_sweep_pendulum)
        "variance": dict(expansion_policy="variance"),
        "variance, 10 samples": dict(expansion_policy="variance", min_samples=10),
        "variance, 50 samples": dict(expansion_policy="variance", min_samples=50),
        # CartPole-v1's section as the wide default, once q_init followed the rewards (2026-12-24)
        "variance, eps end 0.01": dict(expansion_policy="variance", exploration_final_eps=0.01),
        "eps end 0.01": dict(exploration_final_eps=0.01),
        # the defaults at LunarLander-v3's section's budget, against that section (run with --envs LunarLander)
        "defaults, 300000 steps": {BUDGET_KEY: 300_000},
    }
    for prefix, (env_id, changes) in SECTION_NEIGHBOURS.items():
        candidates.update(_neighbours(prefix, section_base(env_id), (*NEIGHBOUR_CHANGES, *changes)))
    if name in candidates:
        return candidates[name]
    # any other changes, named as above: "current gamma 0.91" (the defaults), "pd gamma 0.99" (a
    # section), "current gamma 0.91, alpha 0.25" (two changes)
    prefix, _, changes = name.partition(" ")
    if changes and (prefix == DEFAULTS_PREFIX or prefix in SECTION_NEIGHBOURS):
        base = {} if prefix == DEFAULTS_PREFIX else section_base(SECTION_NEIGHBOURS[prefix][0])
        changed = dict(base)
        for change in changes.split(", "):
            changed.update(neighbour_change(change, base))
        return changed
    raise SystemExit(
        f"unknown candidate {name!r}; known: {list(candidates)}, or one of "
        f"{[DEFAULTS_PREFIX, *SECTION_NEIGHBOURS]} and a change"
    )


DEFAULTS_PREFIX = "current"


def section_base(env_id: str) -> dict[str, Any]:
    """hfql.yml's section of ``env_id`` as HFQL arguments, with the section's budget."""
    section = tuned_hyperparameters(env_id, with_run_keys=True)
    return {**tuned_hyperparameters(env_id), BUDGET_KEY: int(section[BUDGET_KEY])}


def seed_list(text: str) -> list[int]:
    """``"0-4,10-14"`` -> [0, 1, 2, 3, 4, 10, 11, 12, 13, 14]: whole numbers and ranges, each at most once."""
    seeds: list[int] = []
    try:
        for part in text.split(","):
            low, _, high = part.strip().partition("-")
            seeds += range(int(low), int(high or low) + 1)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a seed list such as 0-4,10-14") from None
    if not seeds or len(set(seeds)) != len(seeds) or min(seeds) < 0:
        raise argparse.ArgumentTypeError(f"{text!r} names no seed, a seed twice or a negative one")
    if max(seeds) >= REPORTING_SEED_BASE:
        raise argparse.ArgumentTypeError(
            f"{text!r} names a reporting seed ({REPORTING_SEED_BASE}+, classic_control.py's); tune below it"
        )
    return seeds


def seed_text(seeds: list[int]) -> str:
    """[0, 1, 2, 10, 11] -> "0-2, 10-11": the inverse of seed_list, for the report."""
    runs: list[list[int]] = []
    for seed in seeds:
        if runs and seed == runs[-1][-1] + 1:
            runs[-1].append(seed)
        else:
            runs.append([seed])
    return ", ".join(f"{r[0]}-{r[-1]}" if len(r) > 1 else str(r[0]) for r in runs)


CANDIDATES = ("current", "variance, no traces", "td_error, no traces", "fuzzy", "q0", "1000d", "uniform")


def split_budget(params: dict[str, Any], zoo_budget: int, quick: bool) -> tuple[dict[str, Any], int]:
    """A candidate's HFQL arguments and its budget: its ``n_timesteps`` (a section's), else the zoo's
    (``--quick``: always the smoke's)."""
    arguments = {key: value for key, value in params.items() if key != BUDGET_KEY}
    return arguments, zoo_budget if quick else int(params.get(BUDGET_KEY, zoo_budget))


def run_job(job: tuple[str, str, int, bool]) -> dict:
    import time as clock

    name, label, seed, quick = job
    task, budgets, _ = task_for(name, quick)
    n_dims = gym.make(task.env_id).observation_space.shape[0]
    params = candidate(label, n_dims)
    arguments, budget = split_budget(params, budgets["default"], quick)
    try:
        result = run(
            task,
            "hfql",
            seed,
            hyperparams=arguments,
            budget=budget,
            clock=clock.process_time,
            eval_seed_base=TUNING_EVAL_SEED_BASE,
        )
    except ValueError as error:  # e.g. the v0.1 default's 7^8 grid on LunarLander: refused by the memory cap
        return dict(task=name, config=label, seed=seed, final_return=float("nan"), error=str(error)[:200])
    return dict(result, config=label, settings=repr(params))


def list_runs(out_dir: Path) -> list[str]:
    """``<stem>: <command>`` for every sweep report in ``out_dir`` (not the smoke's ``_quick`` ones),
    by stem; a SystemExit naming the folder when it holds none."""
    reports = sorted(p for p in Path(out_dir).glob("defaults_sweep*.md") if not p.stem.endswith("_quick"))
    if not reports:
        raise SystemExit(
            f"no defaults_sweep*.md report in {out_dir}: run a sweep first, or pass its --out-dir"
        )
    return [f"{report.stem}: {recorded_command(report)}" for report in reports]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--candidates", default=";".join(CANDIDATES), help="';'-separated names")
    parser.add_argument(
        "--envs", default="CartPole,Acrobot,Pendulum,LunarLander", help="the tasks past two inputs"
    )
    parser.add_argument("--seeds", type=int, default=2, help="tuning seeds 0 to N - 1")
    parser.add_argument(
        "--seed-list", type=seed_list, default=None, help="the tuning seeds instead, e.g. 0-4,10-14"
    )
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--stem", default="defaults_sweep", help="name of the report files")
    parser.add_argument("--out-dir", type=Path, default=OUT_DIR)
    parser.add_argument(
        "--list-runs", action="store_true", help="print the command of every report in --out-dir, and stop"
    )
    args = parser.parse_args(argv)
    if args.list_runs:
        print("\n".join(list_runs(args.out_dir)))
        return
    labels = [c.strip() for c in args.candidates.split(";")]
    for label in labels:  # an unknown name stops the sweep before it trains anything
        candidate(label, n_dims=2)
    names = [n.strip() for n in args.envs.split(",")]
    started = time.perf_counter()
    seeds = args.seed_list if args.seed_list is not None else list(range(args.seeds))
    jobs = [(name, label, seed, args.quick) for label in labels for name in names for seed in seeds]
    results = run_jobs(
        run_job,
        jobs,
        args.workers,
        describe=lambda r: f"{r['config']:>22} {r['task']:>22} {r['final_return']:.1f}",
    )
    randoms = {name: random_score(name, args.quick) for name in names}
    lines = [
        "# Choosing HFQL's defaults",
        "",
        f"Command: `{command_line('defaults_sweep.py', sys.argv[1:] if argv is None else argv)}` "
        f"({(time.perf_counter() - started) / 60:.1f} min). Tuning seeds {seed_text(seeds)}, the zoo's budget per "
        f"task (a row whose settings name `n_timesteps`: that budget), final return on held-out env seeds {TUNING_EVAL_SEED_BASE}+; *share*: of the way from random to the zoo's score "
        "(the issue's default goals: 90 % on CartPole, MountainCar-v0 and MountainCarContinuous-v0, 50 % on "
        "the rest); *rules*: the median over the seeds of the rules each run ends with.",
        "",
        "| candidate | " + " | ".join(TARGETS[n].env_id for n in names) + " | goals met |",
        "|---|" + "---|" * (len(names) + 1),
    ]
    rows = []
    for label in labels:
        cells, met = [], 0
        for name in names:
            runs = [r for r in results if r["config"] == label and r["task"] == name]
            finals = [r["final_return"] for r in runs]
            rules = [r["n_rules"] for r in runs if r.get("n_rules") is not None]
            mean, _ = interval95(finals)
            target = TARGETS[name]
            share = (mean - randoms[name]) / (target.zoo_score - randoms[name])
            met += bool(share >= target.default_share)
            worst = f"; worst {min(finals):.1f}" if len(finals) > 1 and np.isfinite(mean) else ""
            grown = f"; {int(np.median(rules)):,} rules" if rules else ""  # the median over the seeds
            cells.append(
                f"{mean:.1f} ({100 * share:.0f} %{worst}{grown})"
                if np.isfinite(mean)
                else "refused (memory cap)"
            )
            rows.append(dict(candidate=label, task=name, finals=finals, share=share, rules=rules))
        lines.append(f"| {label} | " + " | ".join(cells) + f" | {met} / {len(names)} |")
    lines += [
        "",
        "Settings per candidate (on top of what `HFQL(env_id)` resolves for the task's inputs):",
        "",
    ]
    lines += [f"- {label}: `{candidate(label, 4)}`" for label in labels]
    write_report(args.out_dir, f"{args.stem}_quick" if args.quick else args.stem, lines, args, rows)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
