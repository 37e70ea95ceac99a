"""Reproduce Table I and Figures 4-6 of Waldock, Carse & Melhuish (2005) on the paper's mountain car.

Run:
    .venv/bin/python benchmarks/paper_table1.py            # the full protocol (writes benchmarks/results/)
    .venv/bin/python benchmarks/paper_table1.py --quick    # a ten-second smoke of the same pipeline

Protocol (the paper's): for each row, 10 trials x 20 runs; a trial is a fixed sequence of 500 episode
start states (position and velocity uniform), the same for each of its runs; runs differ only in their
exploration stream. After the 500 episodes each run's greedy policy is tested from 100 test points, the
centres of a 10 x 10 grid of cells over the state space, each for at most --test-max-steps steps.
Measures: "steps" is the mean number of steps to the goal over the test points that reach it. Completion
is read two ways: "% reached", the share of test points that reach the goal, and "% reward > 0", the
paper's "percentage of test points that result in a positive reward signal" read as the test run's
summed reward > 0 (a wall hit costs -1, the goal pays 1 - |v|/0.07 < 1: the goal without touching the
wall). The paper's column is compared with the summed-reward reading. A row's figure is the mean over
its 200 runs; its 95 % interval is a t interval over the 10 trial means (the runs of a trial share their
start states, so trials, not runs, are the independent units).

The paper gives no alpha, gamma or epsilon; ours are the arguments below, and the sensitivity table
varies them. The paper starts every q at zero, as the main table does. Hierarchical rows grow with
HFQL's default growth (issue 10, chosen on seeds 1 and 2 by benchmarks/growth_tuning.py; --seed 0, the
default here, is the reporting seed that tuning never saw); the "growth options" table turns its
options off one at a time.
"""

from __future__ import annotations

import argparse
import inspect
import json
import sys
import time
from pathlib import Path

import numpy as np
from harness import arguments_record, command_line
from paper_protocol import (
    BANG_BANG,
    GOAL_REGION,
    GROWTH_ARGUMENTS,
    GROWTH_OPTIONS,
    OLD_GROWTH,
    PAPER_UPDATE,
    RULE_BASES,
    START_GRID,
    WALL_REGION,
    Row,
    fmt,
    protocol_inputs,
)

from sb3_hfql import HFQL
from sb3_hfql.batched import run_batch, test_grid
from sb3_hfql.config import EXPANSION_POLICIES, SCALED_DEFAULTS, scaled_default

# --- arguments (CleanRL style: all the knobs at the top) ------------------------------------------
parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
parser.add_argument("--quick", action="store_true", help="2 trials x 2 runs x 50 episodes, no sensitivity")
parser.add_argument("--trials", type=int, default=10)
parser.add_argument("--runs", type=int, default=20, help="runs per trial")
parser.add_argument("--episodes", type=int, default=500)
parser.add_argument("--alpha", type=float, default=0.1, help="learning rate")
parser.add_argument("--gamma", type=float, default=0.98)
parser.add_argument("--epsilon", type=float, default=0.1, help="per-rule exploration rate")
parser.add_argument("--test-max-steps", type=int, default=1000)
parser.add_argument("--curve-every", type=int, default=10, help="episodes between two points of Fig. 5")
parser.add_argument("--seed", type=int, default=0)
parser.add_argument("--output-dir", type=Path, default=Path(__file__).parent / "results")
parser.add_argument("--no-sensitivity", action="store_true")
parser.add_argument("--no-figures", action="store_true")
parser.add_argument("--only-paper-rows", action="store_true", help="Table I's 8 rows only (a timing run)")
parser.add_argument(
    "--start-grid",
    type=int,
    default=None,
    help="grow the hierarchical rows from N sets per input (default: START_GRID's); results get a "
    "_start<N>_seed<S> suffix",
)
parser.add_argument(
    "--lever",
    action="append",
    default=[],
    metavar="NAME=VALUE",
    help="one of issue 18's learner levers on every row (e.g. replay_buffer_size=20000; repeatable): "
    "Table I with it against the pinned paper settings; results get a _lever_<name>-<value> suffix",
)


def lever_settings(texts: list[str]) -> dict:
    """--lever NAME=VALUE pairs as HFQL arguments (values as Python literals)."""
    import ast

    settings = {}
    for text in texts:
        name, sep, value = text.partition("=")
        if not sep or name not in LEVER_NAMES:
            raise SystemExit(f"--lever takes NAME=VALUE with NAME one of {sorted(LEVER_NAMES)}, got {text!r}")
        settings[name] = ast.literal_eval(value)
    return settings


LEVER_NAMES = {
    "step_size_decay",
    "exploration_visits",
    "replay_buffer_size",
    "replay_steps",
    "action_centres",
}

# The paper's Table I: (steps taken, % completed).
PAPER = {
    ("QL", 25): (91.19, 55.0),
    ("QL", 100): (79.47, 76.7),
    ("FQL", 25): (86.29, 60.6),
    ("FQL", 100): (76.34, 81.6),
    ("HQL", 25): (80.85, 64.4),
    ("HQL", 100): (77.37, 70.7),
    ("HFQL", 25): (80.38, 67.4),
    ("HFQL", 100): (71.65, 73.6),  # the paper's HFQL row reports 93.7 rules on average
}
# The paper's claim: each hierarchical row against the uniform row of the same budget.
CLAIMS = [(("HQL", 25), ("QL", 25)), (("HFQL", 25), ("FQL", 25)), (("HFQL", 100), ("FQL", 100))]
STEPS_SLACK = 1.05  # "mean steps at most 5 % worse"

ABLATED = [("HFQL", 25), ("HQL", 25), ("HFQL", 100)]
GOAL_ROW = "HQL ±1 λ td_error"  # the bang-bang row the sensitivity table and Fig. 6 also show
# The fuzzy 25-rule goal: a hierarchical triangular row completing >= 95 % in <= 62 steps.
FUZZY_GOAL = (95.0, 62.0)


def default_growth() -> dict:
    """HFQL's defaults for the growth arguments (what a hierarchical rule base grows with)."""
    signature = inspect.signature(HFQL.__init__)
    defaults = {name: signature.parameters[name].default for name in GROWTH_ARGUMENTS}
    # None: the default of a grown rule base over the car's two inputs (sb3_hfql.config.SCALED_DEFAULTS)
    return {
        name: scaled_default(name, value, "paper") if name in SCALED_DEFAULTS else value
        for name, value in defaults.items()
    }


def ablation_specs(key: tuple[str, int]) -> list[tuple[str, dict]]:
    """One row per growth option moved off its default (to the old value, else to the alternative),
    then all of them at their old values: (label, HFQL arguments)."""
    defaults = default_growth()
    specs = [("default growth", dict(RULE_BASES[key]))]
    for name in GROWTH_ARGUMENTS:
        old, alternative = GROWTH_OPTIONS[name]
        value = old if defaults[name] != old else alternative
        if key[0] == "HQL" and name == "split_geometry":
            continue  # crisp cells halve in either geometry
        specs.append((f"{name}={value!r}", dict(RULE_BASES[key], **{name: value})))
    specs.append(("old growth (before issue 10)", dict(RULE_BASES[key], **OLD_GROWTH)))
    return specs


# One row per expansion policy: its HFQL arguments (variance is the default at two inputs).
POLICY_ROWS = {name: {} if name == "variance" else dict(expansion_policy=name) for name in EXPANSION_POLICIES}


def fuzzy_goal_specs() -> list[tuple[str, int, dict]]:
    """Hierarchical triangular 25-rule candidates for the fuzzy goal (settings in the names)."""
    base = dict(membership="triangular", max_rules=25)
    return [
        ("HFQL 25 default, q=0", 25, dict(RULE_BASES[("HFQL", 25)])),
        ("HFQL 25 ±1 λ td_error", 25, dict(base, grid=4, **BANG_BANG, expansion_policy="td_error")),
        ("HFQL 25 ±1 λ variance", 25, dict(base, grid=4, **BANG_BANG)),
        (
            "HFQL 25 ±1 λ disagreement, action",
            25,
            dict(base, grid=4, **BANG_BANG, expansion_policy="disagreement", split_dims="action"),
        ),
        # the best fuzzy 25-rule row of the seed-1 screen (growth_tuning.py, "HFQL 25 g26 bang td_error
        # action"): 2 x 6 sets, coarse in position, split where the greedy push changes
        (
            "HFQL 25 ±1 λ td_error, action, from 2 x 6",
            25,
            dict(base, grid=(2, 6), **BANG_BANG, expansion_policy="td_error", split_dims="action"),
        ),
    ]


def bang_bang_specs() -> list[tuple[str, int, dict]]:
    """The rows with BANG_BANG settings: (name, budget, HFQL arguments)."""
    specs = [
        ("QL ±1 λ", 25, dict(RULE_BASES[("QL", 25)], **BANG_BANG)),
        ("FQL ±1 λ", 25, dict(RULE_BASES[("FQL", 25)], **BANG_BANG)),
        ("FQL ±1 λ (4 x 4)", 16, dict(membership="triangular", grid=4, **BANG_BANG)),
    ]
    specs += [
        (f"HQL ±1 λ {name}", 25, dict(RULE_BASES[("HQL", 25)], **BANG_BANG, **policy))
        for name, policy in POLICY_ROWS.items()
    ]
    return specs


def beyond_specs() -> list[tuple[str, int, dict]]:
    """Optimistic q (=1, the largest reward) with the paper's candidates, each expansion policy."""
    specs = [
        ("QL q=1", 25, dict(RULE_BASES[("QL", 25)], q_init=1.0)),
        ("FQL q=1", 25, dict(RULE_BASES[("FQL", 25)], q_init=1.0)),
    ]
    for algorithm in ("HQL", "HFQL"):
        specs += [
            (f"{algorithm} q=1 {name}", 25, dict(RULE_BASES[(algorithm, 25)], q_init=1.0, **policy))
            for name, policy in POLICY_ROWS.items()
        ]
    specs += [
        ("FQL q=1", 100, dict(RULE_BASES[("FQL", 100)], q_init=1.0)),
        ("HFQL q=1 variance", 100, dict(RULE_BASES[("HFQL", 100)], q_init=1.0)),
    ]
    return specs + bang_bang_specs()


def reference_specs() -> list[tuple[str, int, dict]]:
    """The uniform grid each hierarchical row starts from, as a row of its own."""
    starts: dict[tuple[str, int], list[str]] = {}
    for (algorithm, budget), grid in START_GRID.items():
        membership = RULE_BASES[(algorithm, budget)]["membership"]
        starts.setdefault((membership, grid), []).append(f"{algorithm} {budget}")
    return [
        (
            f"{'QL' if membership == 'crisp' else 'FQL'} {grid} x {grid} (the start of {' and '.join(rows)})",
            grid * grid,
            dict(membership=membership, grid=grid),
        )
        for (membership, grid), rows in starts.items()
    ]


def run_row(name, budget, kwargs, starts, seeds, args, trials, test_every=0) -> Row:
    result = run_batch(
        kwargs,
        starts,
        seeds,
        args.epsilon,
        test_grid(10),
        test_every=test_every,
        test_max_steps=args.test_max_steps,
    )
    row = Row(name, budget, kwargs, result, trials)
    s = row.summary()
    print(
        f"{name:40s} {budget:4d}: {fmt(s['steps'])} steps, {fmt(s['completed'])} % reached, "
        f"{fmt(s['positive'])} % reward > 0, {s['env_steps_per_second'] / 1e6:.1f}M steps/s",
        flush=True,
    )
    return row


def run_rows(specs, base, starts, seeds, args) -> list[Row]:
    return [
        run_row(name, budget, dict(base, **kwargs), starts, seeds, args, args.trials)
        for name, budget, kwargs in specs
    ]


def main() -> None:
    args = parser.parse_args()
    if args.quick:
        args.trials, args.runs, args.episodes = 2, 2, 50
        args.no_sensitivity = True
    out = args.output_dir
    out.mkdir(parents=True, exist_ok=True)
    suffix = "_quick" if args.quick else ""
    if args.start_grid is not None:
        suffix += f"_start{args.start_grid}_seed{args.seed}"
    base = dict(learning_rate=args.alpha, gamma=args.gamma, q_init=0.0, **PAPER_UPDATE)
    levers = lever_settings(args.lever)
    base.update(levers)
    for name, value in levers.items():
        suffix += f"_lever_{name}-{value}"
    starts, seeds = protocol_inputs(args.trials, args.runs, args.episodes, args.seed)

    # Compile once, outside every measured figure.
    tic = time.perf_counter()
    run_batch(dict(base, **RULE_BASES[("HFQL", 25)]), starts[:2, :3], seeds[:2], args.epsilon, test_grid(2))
    compile_seconds = time.perf_counter() - tic

    # --- Table I, the paper's settings (q starts at zero) ----------------------------------------------
    wall = time.perf_counter()
    paper_specs = [
        (algorithm, budget, start_grid(rule_base, args.start_grid))
        for (algorithm, budget), rule_base in RULE_BASES.items()
    ]
    rows = run_rows(paper_specs, base, starts, seeds, args)
    timing = dict(
        compile_seconds=compile_seconds,
        protocol_seconds=time.perf_counter() - wall,
        engine_seconds=sum(row.result.seconds for row in rows),
        train_steps=sum(int(row.result.env_steps.sum()) for row in rows),
    )
    sections: dict[str, list[Row]] = {"paper": rows}
    if not args.only_paper_rows:
        sections["reference"] = run_rows(reference_specs(), base, starts, seeds, args)
        sections["ablation"] = [
            row
            for key in ABLATED
            for row in run_rows(
                [(f"{key[0]} {key[1]}: {label}", key[1], kwargs) for label, kwargs in ablation_specs(key)],
                base,
                starts,
                seeds,
                args,
            )
        ]
        sections["fuzzy_goal"] = run_rows(fuzzy_goal_specs(), base, starts, seeds, args)
        sections["beyond"] = run_rows(beyond_specs(), base, starts, seeds, args)
    sensitivity = [] if args.no_sensitivity or args.only_paper_rows else run_sensitivity(args)
    figures = (
        []
        if args.no_figures or args.only_paper_rows
        else make_figures(args, starts, seeds, sections, out, suffix)
    )
    write_report(args, sections, sensitivity, figures, out, suffix, timing)


def start_grid(rule_base: dict, grid: int | None) -> dict:
    """A Table I row's rule base, a hierarchical one grown from ``grid`` sets per input if given."""
    if grid is None or "max_rules" not in rule_base:
        return dict(rule_base)
    return dict(rule_base, grid=grid)


def run_sensitivity(args) -> list[dict]:
    """alpha, gamma and epsilon one at a time on four rows, 3 trials x 10 runs (start seed --seed + 1)."""
    s_trials, s_runs = 3, 10
    s_starts, s_seeds = protocol_inputs(s_trials, s_runs, args.episodes, args.seed + 1)
    grid_values = {"alpha": [0.05, 0.1, 0.3], "gamma": [0.95, 0.98, 0.99], "epsilon": [0.05, 0.1, 0.2]}
    subjects = [
        ("FQL 25", dict(RULE_BASES[("FQL", 25)], q_init=0.0)),
        ("HQL 25", dict(RULE_BASES[("HQL", 25)], q_init=0.0)),
        ("HFQL 25", dict(RULE_BASES[("HFQL", 25)], q_init=0.0)),
        *[(f"{name} {budget}", spec) for name, budget, spec in bang_bang_specs() if name == GOAL_ROW],
    ]
    sensitivity = []
    for label, rule_base in subjects:
        for knob, values in grid_values.items():
            for value in values:
                alpha = value if knob == "alpha" else args.alpha
                gamma = value if knob == "gamma" else args.gamma
                epsilon = value if knob == "epsilon" else args.epsilon
                kwargs = dict(rule_base, learning_rate=alpha, gamma=gamma)
                result = run_batch(
                    kwargs, s_starts, s_seeds, epsilon, test_grid(10), test_max_steps=args.test_max_steps
                )
                summary = Row(label, 25, kwargs, result, s_trials).summary()
                sensitivity.append(dict(summary, knob=knob, value=value, epsilon=epsilon))
                print(
                    f"sensitivity {label} {knob}={value}: {summary['steps']:.1f} steps, "
                    f"{summary['completed']:.1f} % reached, {summary['positive']:.1f} % reward > 0",
                    flush=True,
                )
    return sensitivity


def make_figures(args, starts, seeds, sections, out, suffix) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sb3_hfql.plotting import plot_partition, plot_value

    names = {"input_names": ["position", "velocity"]}
    written = []
    by_key = {(row.name, row.rules_budget): row for row in sections["paper"]}
    # Fig. 4: value surfaces of QL and FQL with 25 rules (run 0 of trial 0).
    for key in [("QL", 25), ("FQL", 25)]:
        path = out / f"fig4_value_{key[0].lower()}{key[1]}{suffix}.png"
        plot_value(by_key[key].result.model(0), path=path, **names)
        written.append(path.name)
    # Fig. 6: the grown partitions of HFQL with 25 and 100 rules.
    for key in [("HFQL", 25), ("HFQL", 100), ("HQL", 25)]:
        path = out / f"fig6_partition_{key[0].lower()}{key[1]}{suffix}.png"
        plot_partition(by_key[key].result.model(0), path=path, **names)
        written.append(path.name)
    # ... and the partition the bang-bang HQL row grew.
    for row in sections["beyond"]:
        if row.name == GOAL_ROW:
            path = out / f"fig6_partition_hql25_bang_bang{suffix}.png"
            plot_partition(row.result.model(0), path=path, **names)
            written.append(path.name)
    # Fig. 5: learning curves of QL and FQL (25 and 100 rules), trial 0's runs, a test every k episodes.
    n_runs = args.runs
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for key in [("QL", 25), ("QL", 100), ("FQL", 25), ("FQL", 100)]:
        kwargs = by_key[key].kwargs
        result = run_batch(
            kwargs,
            starts[:n_runs],
            seeds[:n_runs],
            args.epsilon,
            test_grid(10),
            test_every=args.curve_every,
            test_max_steps=args.test_max_steps,
        )
        episodes = args.curve_every * (np.arange(result.curve_steps.shape[1]) + 1)
        axes[0].plot(episodes, np.nanmean(result.curve_steps, axis=0), label=f"{key[0]} {key[1]}")
        axes[1].plot(episodes, 100 * np.nanmean(result.curve_completed, axis=0), label=f"{key[0]} {key[1]}")
    axes[0].set(xlabel="episode", ylabel="steps to the goal (completed test points)", title="Fig. 5: steps")
    axes[1].set(xlabel="episode", ylabel="% of test points reaching the goal", title="Fig. 5: completion")
    for ax in axes:
        ax.legend()
        ax.grid(alpha=0.3)
    fig.suptitle(f"Learning curves, mean of {n_runs} runs of trial 0 (q starts at 0)")
    fig.tight_layout()
    path = out / f"fig5_learning_curves{suffix}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    written.append(path.name)
    return written


# --- the report -------------------------------------------------------------------------------------

RESULT_HEADER = "| Steps | % reached | % reward > 0 | Rules (mean) | M env steps/s |"


def result_cells(s: dict) -> str:
    return (
        f"{fmt(s['steps'], s['steps_ci'])} | {fmt(s['completed'], s['completed_ci'])} | "
        f"{fmt(s['positive'], s['positive_ci'])} | {s['rules']:.1f} | {s['env_steps_per_second'] / 1e6:.1f} |"
    )


def growth_cells(g: dict | None) -> str:
    if not g:
        return "- | - | - | - | - |"
    filled = f"{100 * g['filled_share']:.0f} % @ {fmt(g['filled_episode_median'], digits=0)}"
    return (
        f"{filled} | {g['last_split_median']:.0f} | {g['splits']:.1f} | {g['distinct_rules']:.1f} | "
        f"{100 * g['wall_share']:.0f} / {100 * g['goal_share']:.0f} |"
    )


GROWTH_HEADER = (
    "| Budget filled (% of runs @ median episode) | Last split (median episode) | Splits | Distinct rules | "
    "Split rules touching wall / goal region (%) |"
)


def claim_lines(paper_rows: list[Row]) -> list[str]:
    """The paper's claim, row by row: hierarchical >= uniform in both completions, steps <= 5 % worse."""
    by_key = {(row.name, row.rules_budget): row.summary() for row in paper_rows}
    lines = []
    for grown_key, uniform_key in CLAIMS:
        g, u = by_key[grown_key], by_key[uniform_key]
        checks = {
            "% reached": g["completed"] >= u["completed"],
            "% reward > 0": g["positive"] >= u["positive"],
            "steps": g["steps"] <= STEPS_SLACK * u["steps"],
        }
        met = all(checks.values())
        lines.append(
            f"- {grown_key[0]} {grown_key[1]} against {uniform_key[0]} {uniform_key[1]}: reached "
            f"{g['completed']:.1f} vs {u['completed']:.1f} %, reward > 0 {g['positive']:.1f} vs "
            f"{u['positive']:.1f} %, steps {g['steps']:.1f} vs {u['steps']:.1f} (ratio "
            f"{g['steps'] / u['steps']:.3f}): **{'met' if met else 'not met'}**"
            + ("" if met else f" ({', '.join(k for k, ok in checks.items() if not ok)} short)")
        )
    return lines


def write_report(args, sections, sensitivity, figures, out, suffix, timing: dict) -> None:
    """table1.md and table1.json; timing: compile/protocol/engine seconds and training env steps."""
    compile_seconds, protocol_seconds = timing["compile_seconds"], timing["protocol_seconds"]
    engine_seconds, train_steps = timing["engine_seconds"], timing["train_steps"]
    command = command_line("paper_table1.py", sys.argv[1:])
    defaults = default_growth()
    paper_rows = sections["paper"]
    lines = [
        "# Table I of Waldock, Carse & Melhuish (2005), reproduced",
        "",
        f"Command: `{command}` (seed {args.seed}). {args.trials} trials x {args.runs} runs x "
        f"{args.episodes} episodes per row; alpha = {args.alpha}, gamma = {args.gamma}, "
        f"epsilon = {args.epsilon} per rule, candidate actions -1, 0, +1."
        + (
            " **Learner levers on every row (not the paper's settings):** "
            + ", ".join(f"`{name}={value!r}`" for name, value in lever_settings(args.lever).items())
            + "."
            if args.lever
            else ""
        ),
        "",
        "Definitions: test points are the centres of a 10 x 10 grid of cells over position [-1.2, 0.5] x "
        f"velocity [-0.07, 0.07]; each greedy test run is capped at {args.test_max_steps} steps. *Steps* is "
        "the mean number of steps to the goal over the test points that reach it. *% reached* is the share "
        "of test points that reach the goal; *% reward > 0* is the paper's \"percentage of test points that "
        "result in a positive reward signal\" read as the test run's summed reward > 0 (a wall hit costs -1, "
        "the goal pays 1 - |v|/0.07 < 1, so only runs that reach the goal without touching the wall count; "
        "at 14 of the 100 test points even a full push right hits the wall). **The paper's column is "
        "compared with the summed-reward reading.** Each figure is the mean over all runs of the row; ± is "
        "the 95 % t interval over the trial means.",
        "",
        "Hierarchical rows grow with HFQL's default growth: "
        + ", ".join(f"`{k}={v!r}`" for k, v in defaults.items())
        + f"; HQL rows start from {START_GRID[('HQL', 25)]} x {START_GRID[('HQL', 25)]} cells, HFQL 25 from a "
        f"{START_GRID[('HFQL', 25)]} x {START_GRID[('HFQL', 25)]} and HFQL 100 from a "
        f"{START_GRID[('HFQL', 100)]} x {START_GRID[('HFQL', 100)]} triangular grid.",
        "",
        "## The paper's settings (every q starts at 0)",
        "",
        "| Algorithm | Rules (budget) | Steps (ours) | Steps (paper) | % reached (ours) | % reward > 0 (ours) "
        "| % completed (paper) | Rules (mean) | M env steps/s |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for row in paper_rows:
        s = row.summary()
        paper_steps, paper_done = PAPER[(row.name, row.rules_budget)]
        lines.append(
            f"| {row.name} | {row.rules_budget} | {fmt(s['steps'], s['steps_ci'])} | {paper_steps:.2f} | "
            f"{fmt(s['completed'], s['completed_ci'])} | {fmt(s['positive'], s['positive_ci'])} | "
            f"{paper_done:.1f} | {s['rules']:.1f} | {s['env_steps_per_second'] / 1e6:.1f} |"
        )
    rates = {f"{r.name} {r.rules_budget}": r.result.steps_per_second / 1e6 for r in paper_rows}
    slowest = min(rates, key=rates.get)
    lines += [
        "",
        f"Wall-clock of these {len(paper_rows)} rows: **{protocol_seconds:.0f} s** on this machine (2 cores), "
        f"after {compile_seconds:.0f} s of one-off numba compilation; {train_steps / 1e6:.0f} million training "
        f"env steps at {train_steps / max(engine_seconds, 1e-9) / 1e6:.1f} million env steps per second "
        f"(training only; the greedy tests come on top); the slowest row, {slowest}, at {rates[slowest]:.1f} "
        "million.",
        "",
        "The paper's claim (hierarchical >= uniform of the same budget in both completions, mean steps at most "
        "5 % worse):",
        "",
        *claim_lines(paper_rows),
        "",
        "## What growth did",
        "",
        "| Row | " + GROWTH_HEADER[2:],
        "|---|---|---|---|---|---|",
    ]
    for row in paper_rows:
        if row.kwargs.get("max_rules"):
            lines.append(f"| {row.name} {row.rules_budget} | {growth_cells(row.summary()['growth'])}")
    lines += [
        "",
        f"For scale: the wall region x <= {WALL_REGION} and the goal region x >= {GOAL_REGION} are each 12 % of "
        "the positions, but a rule's support spans many positions, so a coarse rule touches one or both.",
    ]
    if "reference" in sections:
        lines += [
            "",
            "## The uniform grids the hierarchical rows grow from",
            "",
            "| Row | Rules " + RESULT_HEADER,
            "|---|---|---|---|---|---|---|",
        ]
        lines += [
            f"| {r.name} | {r.rules_budget} | {result_cells(r.summary())}" for r in sections["reference"]
        ]
    if "ablation" in sections:
        lines += [
            "",
            "## Growth options, one at a time (the same protocol)",
            "",
            "Each row moves one growth argument off HFQL's default (to its value before issue 10, or where the "
            "default kept that value, to the alternative); the last row of each block is the growth this table "
            "used before issue 10.",
            "",
            "| Row " + RESULT_HEADER + GROWTH_HEADER[1:],
            "|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        lines += [
            f"| {r.name} | {result_cells(r.summary())} {growth_cells(r.summary()['growth'])}"
            for r in sections["ablation"]
        ]
    if "fuzzy_goal" in sections:
        goal_rows = sections["fuzzy_goal"]
        best = max(
            goal_rows, key=lambda r: (r.summary()["completed"] >= FUZZY_GOAL[0], -r.summary()["steps"])
        )
        b = best.summary()
        met = b["completed"] >= FUZZY_GOAL[0] and b["steps"] <= FUZZY_GOAL[1]
        lines += [
            "",
            f"## The fuzzy 25-rule goal: >= {FUZZY_GOAL[0]:.0f} % reached in <= {FUZZY_GOAL[1]:.0f} steps",
            "",
            "Hierarchical triangular rows, 25 rules; *±1 λ*: candidates -1 and +1, q = 1, FQL(λ) with λ = 0.95 "
            "and replacing traces, grown from 4 x 4. Ceilings: 49.4 steps (minimum time), 51.8 (push along the "
            "velocity), 60.9 (the policy that maximises the discounted reward at gamma 0.98).",
            "",
            "| Row " + RESULT_HEADER,
            "|---|---|---|---|---|---|",
        ]
        lines += [f"| {r.name} | {result_cells(r.summary())}" for r in goal_rows]
        lines += [
            "",
            f"Goal: **{'met' if met else 'not met'}**; best row: {best.name}, {b['completed']:.1f} % in "
            f"{b['steps']:.1f} steps.",
        ]
    if "beyond" in sections:
        lines += [
            "",
            "## Beyond the paper: optimistic start, other expansion policies, bang-bang candidates",
            "",
            "q=1 rows start every q at 1 (the largest reward) with the paper's three candidates. *±1 λ* rows "
            "also take two candidates (-1, +1: full push either way), start at q=1 and learn with FQL(λ), "
            'λ = 0.95, replacing traces (`trace_kind="replacing"`). Same alpha, gamma, epsilon, protocol and '
            "default growth as above.",
            "",
            "| Row | Rules (budget) " + RESULT_HEADER,
            "|---|---|---|---|---|---|---|",
        ]
        lines += [f"| {r.name} | {r.rules_budget} | {result_cells(r.summary())}" for r in sections["beyond"]]
    if sensitivity:
        lines += [
            "",
            f"## Sensitivity (3 trials x 10 runs, start seed {args.seed + 1}, one knob varied at a time)",
            "",
            "FQL 25, HQL 25 and HFQL 25 with the paper's settings (q starts at 0); the bang-bang HQL row with "
            "its own.",
            "",
            "| Row | Knob | Value | Steps | % reached | % reward > 0 |",
            "|---|---|---|---|---|---|",
        ]
        for s in sensitivity:
            lines.append(
                f"| {s['row']} | {s['knob']} | {s['value']} | {fmt(s['steps'], s['steps_ci'])} | "
                f"{fmt(s['completed'], s['completed_ci'])} | {fmt(s['positive'], s['positive_ci'])} |"
            )
    if figures:
        lines += ["", "## Figures", ""] + [f"![{name}]({name})" for name in figures]
    (out / f"table1{suffix}.md").write_text("\n".join(lines) + "\n")
    raw = {
        "args": arguments_record(args),
        "default_growth": {k: v for k, v in defaults.items()},
        **{f"{name}_rows": [r.summary() for r in rows] for name, rows in sections.items()},
        "sensitivity": sensitivity,
        "protocol_seconds": protocol_seconds,
        "compile_seconds": compile_seconds,
        "train_env_steps": train_steps,
        "env_steps_per_second": train_steps / max(engine_seconds, 1e-9),
    }
    (out / f"table1{suffix}.json").write_text(json.dumps(raw, indent=1, default=float))
    print((out / f"table1{suffix}.md").read_text())


if __name__ == "__main__":
    main()
