"""Tuning the growth of hierarchical rule bases (issue 10) on seeds the reported table never sees.

Run:
    .venv/bin/python benchmarks/growth_tuning.py --seed 1                 # every config, 4 trials x 10 runs
    .venv/bin/python benchmarks/growth_tuning.py --seed 2 --configs a,b   # some of them
    .venv/bin/python benchmarks/growth_tuning.py --list                   # the config names
    .venv/bin/python benchmarks/growth_tuning.py --seed 3 --trials 10 --runs 20 --configs coarse --tag _coarse
                       # issue 18: growth from 2 sets per input against the uniform grids of Table I's claim

Each config is a row of ``paper_table1.py``'s protocol (the paper's mountain car, 500 episodes,
the greedy test from the 10 x 10 grid of cell centres) with fewer trials and runs, and its
--seed (start states and run seeds) is never 0: ``paper_table1.py --seed 0`` reports the
chosen settings on the full protocol. Writes growth_tuning_seed<SEED>.md/.json (--tag adds to
the name) with both completion readings and what growth did.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from harness import arguments_record
from paper_protocol import BANG_BANG, OLD_GROWTH, PAPER_UPDATE, RULE_BASES, Row, fmt, protocol_inputs

from sb3_hfql.batched import run_batch, test_grid

parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
parser.add_argument("--seed", type=int, default=1)
parser.add_argument("--trials", type=int, default=4)
parser.add_argument("--runs", type=int, default=10, help="runs per trial")
parser.add_argument("--episodes", type=int, default=500)
parser.add_argument("--epsilon", type=float, default=0.1)
parser.add_argument(
    "--configs",
    default="all",
    help="comma-separated names, 'all', or 'coarse' (issue 18's coarse-start screen)",
)
parser.add_argument("--list", action="store_true", help="print the config names and stop")
parser.add_argument("--tag", default="", help="added to the output file names")
parser.add_argument("--output-dir", type=Path, default=Path(__file__).parent / "results" / "tuning")

PAPER = dict(learning_rate=0.1, gamma=0.98, q_init=0.0, **PAPER_UPDATE)
# The growth of the rows before issue 10: split at every episode start, evidence of 5 samples.
OLD = dict(OLD_GROWTH, splits_per_episode=1)


def hfql(budget: int, grid: int = 3, **growth) -> tuple[int, dict]:
    return budget, dict(PAPER, membership="triangular", grid=grid, max_rules=budget, **dict(OLD, **growth))


def hql(budget: int, grid: int = 2, **growth) -> tuple[int, dict]:
    return budget, dict(PAPER, membership="crisp", grid=grid, max_rules=budget, **dict(OLD, **growth))


def uniform(name: str, budget: int) -> tuple[int, dict]:
    return budget, dict(PAPER, **RULE_BASES[(name, budget)])


def fql(grid, **settings) -> tuple[int, dict]:
    """A uniform triangular grid (a reference row), e.g. the grid a hierarchical row grows from."""
    n = int(np.prod(grid)) if not np.isscalar(grid) else int(grid) ** 2
    return n, dict(PAPER, membership="triangular", grid=grid, **settings)


# The bang-bang settings of paper_table1.py: candidates -1/+1, q = 1, FQL(lambda) 0.95 replacing.
BANG = BANG_BANG  # the bang-bang settings of paper_table1.py


# One growth option at a time, from the rows' old growth (OLD).
ONE_AT_A_TIME = {
    "old": {},
    "i10": dict(split_interval=10),
    "i30": dict(split_interval=30),
    "margin 2": dict(split_margin=2.0),
    "window 200": dict(raw_score_window=200),
    "mature 100": dict(split_maturity=True, min_samples=100),
    "replace": dict(split_geometry="replace"),
    "widest": dict(split_dims="widest"),
    "action": dict(split_dims="action"),
    "td_error": dict(expansion_policy="td_error"),
    "disagreement": dict(expansion_policy="disagreement", min_samples=20),
    "step": dict(split_timing="step"),
}

# Combinations of the options that helped one at a time on seed 1.
COMBINATIONS = {
    "mature+margin": dict(split_maturity=True, min_samples=100, split_margin=2.0),
    "mature+step": dict(split_maturity=True, min_samples=100, split_timing="step"),
    "margin+step": dict(split_margin=2.0, split_timing="step"),
    "mature+margin+step": dict(split_maturity=True, min_samples=100, split_margin=2.0, split_timing="step"),
    "mature+margin+step+window": dict(
        split_maturity=True, min_samples=100, split_margin=2.0, split_timing="step", raw_score_window=200
    ),
    "mature+margin1.5": dict(split_maturity=True, min_samples=100, split_margin=1.5),
}

# Growth from the coarsest start, 2 sets per input (issue 18): HFQL's default growth (no growth
# argument given) and one or two options moved, on the three rows Table I's claim compares.
COARSE_START = {
    "default": {},
    "i5": dict(split_interval=5),
    "i10": ONE_AT_A_TIME["i10"],
    "i20": dict(split_interval=20),
    "min 100": dict(min_samples=100),
    "min 300": dict(min_samples=300),
    "mature": dict(split_maturity=True),
    "mature 100": ONE_AT_A_TIME["mature 100"],
    "margin 2": ONE_AT_A_TIME["margin 2"],
    "mature+margin": COMBINATIONS["mature+margin"],
    "widest": ONE_AT_A_TIME["widest"],
    "widest i5": dict(split_dims="widest", split_interval=5),
    "td_error": ONE_AT_A_TIME["td_error"],
    "window 200": ONE_AT_A_TIME["window 200"],
    "step": ONE_AT_A_TIME["step"],
}
COARSE_ROWS = {"HQL 25": ("crisp", 25), "HFQL 25": ("triangular", 25), "HFQL 100": ("triangular", 100)}
# The uniform grid of the same budget each coarse row must beat on both readings (Table I's claim).
COARSE_REFERENCE = {"HQL 25": "QL 25", "HFQL 25": "FQL 25", "HFQL 100": "FQL 100"}


CONFIGS: dict[str, tuple[int, dict]] = {
    "FQL 25": uniform("FQL", 25),
    "FQL 100": uniform("FQL", 100),
    "QL 25": uniform("QL", 25),
    "HFQL 25 old": hfql(25),
    "HFQL 100 old": hfql(100),
    "HQL 25 old": hql(25),
    # one option at a time on HFQL 25
    "HFQL 25 interval 20": hfql(25, split_interval=20),
    "HFQL 25 mature": hfql(25, split_maturity=True),
    "HFQL 25 mature 50": hfql(25, split_maturity=True, min_samples=50),
    "HFQL 25 margin 2": hfql(25, split_margin=2.0),
    "HFQL 25 window 100": hfql(25, raw_score_window=100),
    "HFQL 25 replace": hfql(25, split_geometry="replace"),
    "HFQL 25 widest": hfql(25, split_dims="widest"),
    "HFQL 25 step": hfql(25, split_timing="step"),
    "HFQL 25 interval 40": hfql(25, split_interval=40),
    "HFQL 25 margin 1.5": hfql(25, split_margin=1.5),
    "HFQL 25 margin 3": hfql(25, split_margin=3.0),
    "HFQL 25 window 1000": hfql(25, raw_score_window=1000),
    "HFQL 25 widest interval 20": hfql(25, split_dims="widest", split_interval=20),
    "HFQL 25 replace interval 20": hfql(25, split_geometry="replace", split_interval=20),
    "HFQL 25 grid 4": hfql(25, grid=4),
    "HFQL 25 grid 4 widest": hfql(25, grid=4, split_dims="widest"),
    "HFQL 25 grid 4 widest interval 20": hfql(25, grid=4, split_dims="widest", split_interval=20),
    # uniform references: the grids hierarchical rows grow from
    "FQL 9": fql(3),
    "FQL 16": fql(4),
    "FQL 36": fql(6),
    "FQL 64": fql(8),
    "FQL 4x6": fql((4, 6)),
    "FQL 6x4": fql((6, 4)),
    "FQL 5x4": fql((5, 4)),
    "FQL 3x8": fql((3, 8)),
    "FQL 3x4": fql((3, 4)),
    # bang-bang candidates
    "FQL 25 bang": fql(5, **BANG),
    "FQL 16 bang": fql(4, **BANG),
    "HFQL 25 bang td_error": hfql(25, **BANG, expansion_policy="td_error"),
    "HFQL 25 grid 4 bang td_error": hfql(25, grid=4, **BANG, expansion_policy="td_error"),
    "HFQL 25 grid 4 bang disagreement": hfql(25, grid=4, **BANG, expansion_policy="disagreement"),
    "HFQL 25 grid 4 bang variance": hfql(25, grid=4, **BANG),
    "HFQL 25 grid 4 bang widest disagreement": hfql(
        25, grid=4, **BANG, expansion_policy="disagreement", split_dims="widest"
    ),
    "HFQL 25 grid 4 bang widest td_error i20": hfql(
        25, grid=4, **BANG, expansion_policy="td_error", split_dims="widest", split_interval=20
    ),
    "HQL 25 bang td_error": hql(25, **BANG, expansion_policy="td_error"),
    "HFQL 25 action": hfql(25, split_dims="action"),
    "HFQL 25 grid 4 action": hfql(25, grid=4, split_dims="action"),
    "HFQL 25 grid 4 action i20": hfql(25, grid=4, split_dims="action", split_interval=20),
    "HFQL 25 action disagreement": hfql(25, split_dims="action", expansion_policy="disagreement"),
    "HFQL 25 grid 4 bang action disagreement": hfql(
        25, grid=4, **BANG, expansion_policy="disagreement", split_dims="action"
    ),
    "HFQL 25 grid 4 bang action td_error": hfql(
        25, grid=4, **BANG, expansion_policy="td_error", split_dims="action"
    ),
    **{
        f"HFQL 25 g{''.join(map(str, np.atleast_1d(grid)))} {label}": hfql(25, grid=grid, **options)
        for grid in (3, 4, (3, 4))
        for label, options in ONE_AT_A_TIME.items()
    },
    **{
        f"HFQL 100 g{grid} {label}": hfql(100, grid=grid, **options)
        for grid in (4, 6, 8)
        for label, options in ONE_AT_A_TIME.items()
        if label != "step"
    },
    **{
        f"HFQL {budget} g{''.join(map(str, np.atleast_1d(grid)))} {label}": hfql(budget, grid=grid, **options)
        for budget, grids in ((25, (3, 4, (3, 4))), (100, (4, 6, 8)))
        for grid in grids
        for label, options in COMBINATIONS.items()
    },
    **{
        f"HQL {budget} g2 {label}": hql(budget, **options)
        for budget in (25, 100)
        for label, options in ONE_AT_A_TIME.items()
        if label not in ("replace", "step")
    },
    "QL 100": uniform("QL", 100),
    # The fuzzy 25-rule goal: coarse in position, refined in velocity where the push flips sign.
    **{
        f"HFQL 25 g{grid[0]}{grid[1]} bang {policy} {dims}": hfql(
            25, grid=grid, **BANG, expansion_policy=policy, split_dims=dims, min_samples=20
        )
        for grid in ((2, 4), (2, 6), (3, 4))
        for policy in ("variance", "td_error", "disagreement")
        for dims in ("action", "widest")
    },
    "FQL 2x4 bang": fql((2, 4), **BANG),
    "FQL 2x12 bang": fql((2, 12), **BANG),
    "FQL 3x8 bang": fql((3, 8), **BANG),
    "QL 16": (16, dict(PAPER, membership="crisp", grid=4)),
    **{
        f"HQL 25 g{grid} {label}": hql(25, grid=grid, **options)
        for grid in (2, 3, 4)
        for label, options in dict(old={}, **COMBINATIONS).items()
        if not (grid == 2 and label == "old")
    },
    **{
        f"HFQL 100 grid {grid} {label}": hfql(100, grid=grid, **options)
        for grid in (4, 6, 8)
        for label, options in {
            "old": {},
            "i10": dict(split_interval=10),
            "action i10": dict(split_dims="action", split_interval=10),
            "widest i10": dict(split_dims="widest", split_interval=10),
        }.items()
    },
    **{
        f"coarse {row} {label}": (
            budget,
            dict(PAPER, membership=membership, grid=2, max_rules=budget, **growth),
        )
        for row, (membership, budget) in COARSE_ROWS.items()
        for label, growth in COARSE_START.items()
    },
}


def main(argv: list[str] | None = None) -> list[dict]:
    args = parser.parse_args(argv)
    if args.list:
        print("\n".join(CONFIGS))
        return []
    if args.seed == 0:
        parser.error("--seed 0 is the reporting seed of paper_table1.py; tune on --seed 1, 2, ...")
    if args.configs == "all":
        names = list(CONFIGS)
    elif args.configs == "coarse":  # the uniform references, then every coarse-start row
        names = list(dict.fromkeys(COARSE_REFERENCE.values())) + [
            n for n in CONFIGS if n.startswith("coarse ")
        ]
    else:
        names = [n.strip() for n in args.configs.split(",")]
    unknown = [n for n in names if n not in CONFIGS]
    if unknown:
        parser.error(f"unknown configs {unknown}; --list shows the names")
    starts, seeds = protocol_inputs(args.trials, args.runs, args.episodes, args.seed)
    budget, kwargs = CONFIGS[names[0]]
    run_batch(kwargs, starts[:2, :3], seeds[:2], args.epsilon, test_grid(2))  # compile outside the timings
    rows = []
    for name in names:
        budget, kwargs = CONFIGS[name]
        tic = time.perf_counter()
        result = run_batch(kwargs, starts, seeds, args.epsilon, test_grid(10))
        summary = Row(name, budget, kwargs, result, args.trials).summary()
        summary["wall_seconds"] = time.perf_counter() - tic
        rows.append(summary)
        print(line_of(summary), flush=True)
        write(args, rows)  # after every row: an interrupted run keeps what it measured
    return rows


def line_of(s: dict) -> str:
    text = (
        f"{s['row']:32s} steps {fmt(s['steps'], s['steps_ci'])}  reached {fmt(s['completed'], s['completed_ci'])}"
        f"  reward>0 {fmt(s['positive'], s['positive_ci'])}  rules {s['rules']:.1f}"
        f"  {s['env_steps_per_second'] / 1e6:.1f}M/s"
    )
    g = s.get("growth")
    if g:
        text += (
            f"  filled {100 * g['filled_share']:.0f}% @ {g['filled_episode_median']:.0f}"
            f"  last {g['last_split_median']:.0f}  splits {g['splits']:.1f}"
            f"  wall {100 * g['wall_share']:.0f}% goal {100 * g['goal_share']:.0f}%"
        )
    return text


def claim_lines(rows: list[dict]) -> list[str]:
    """Each coarse-start row against the uniform grid of its budget, where both are in ``rows``:
    Table I's claim, read as at least the uniform row's % reached and % reward > 0."""
    by_name = {s["row"]: s for s in rows}
    lines = []
    for s in rows:
        parts = s["row"].split(" ")
        if parts[0] != "coarse" or " ".join(parts[1:3]) not in COARSE_REFERENCE:
            continue
        reference = by_name.get(COARSE_REFERENCE[" ".join(parts[1:3])])
        if reference is None:
            continue
        reached = s["completed"] - reference["completed"]
        positive = s["positive"] - reference["positive"]
        verdict = "**beats it on both**" if reached >= 0 and positive >= 0 else "not met"
        lines.append(
            f"- {s['row']} against {reference['row']}: reached {reached:+.1f}, reward > 0 {positive:+.1f} points: {verdict}"
        )
    if lines:
        lines = [
            "",
            "Against the uniform grid of the same budget (Table I's claim, both readings):",
            "",
        ] + lines
    return lines


def write(args, rows: list[dict]) -> None:
    """The report of these rows, after the rows of earlier runs with the same protocol (rerun
    names replace their old rows), so several invocations build one file."""
    out = args.output_dir
    out.mkdir(parents=True, exist_ok=True)
    stem = f"growth_tuning_seed{args.seed}{args.tag}"
    protocol = {k: str(getattr(args, k)) for k in ("seed", "trials", "runs", "episodes", "epsilon")}
    previous = out / f"{stem}.json"
    if previous.exists():
        old = json.loads(previous.read_text())
        if all(old["args"].get(k) == v for k, v in protocol.items()):
            fresh = {s["row"] for s in rows}
            rows = [s for s in old["rows"] if s["row"] not in fresh] + rows
    lines = [
        f"# Growth tuning, seed {args.seed} ({args.trials} trials x {args.runs} runs x {args.episodes} episodes)",
        "",
        f"Command: `python benchmarks/growth_tuning.py --seed {args.seed} --trials {args.trials} "
        f"--runs {args.runs} --configs ...`. Reached: % of test points reaching the goal; reward > 0: "
        "the paper's reading (summed reward of the test run > 0). Filled: % of runs whose budget "
        "filled, at the median episode of their last split.",
        "",
        "| Config | Steps | % reached | % reward > 0 | Rules | Filled (% @ episode) | Last split | "
        "Splits | Wall / goal share | M steps/s |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for s in rows:
        g = s.get("growth")
        growth = (
            f"{100 * g['filled_share']:.0f} @ {fmt(g['filled_episode_median'], digits=0)} | "
            f"{g['last_split_median']:.0f} | {g['splits']:.1f} | "
            f"{100 * g['wall_share']:.0f} / {100 * g['goal_share']:.0f} %"
            if g
            else "- | - | - | -"
        )
        lines.append(
            f"| {s['row']} | {fmt(s['steps'], s['steps_ci'])} | {fmt(s['completed'], s['completed_ci'])} | "
            f"{fmt(s['positive'], s['positive_ci'])} | {s['rules']:.1f} | {growth} | "
            f"{s['env_steps_per_second'] / 1e6:.1f} |"
        )
    lines += claim_lines(rows)
    (out / f"{stem}.md").write_text("\n".join(lines) + "\n")
    raw = {"args": arguments_record(args), "rows": rows}
    (out / f"{stem}.json").write_text(json.dumps(raw, indent=1, default=float))


if __name__ == "__main__":
    main()
