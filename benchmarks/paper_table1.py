"""Reproduce Table I and Figures 4-6 of Waldock, Carse & Melhuish (2005) on the paper's mountain car.

Run:
    .venv/bin/python benchmarks/paper_table1.py            # the full protocol (writes benchmarks/results/)
    .venv/bin/python benchmarks/paper_table1.py --quick    # a one-minute smoke of the same pipeline

Protocol (the paper's): for each row, 10 trials x 20 runs; a trial is a fixed sequence of 500 episode
start states (position and velocity uniform), the same for each of its runs; runs differ only in their
exploration stream. After the 500 episodes each run's greedy policy is tested from 100 test points, the
centres of a 10 x 10 grid of cells over the state space, each for at most --test-max-steps steps.
Measures: "steps" is the mean number of steps to the goal over the test points that reach it; "%
completed" is the share of test points that reach it (a positive reward). A row's figure is the mean
over its 200 runs; its 95 % interval is a t interval over the 10 trial means (the runs of a trial share
their start states, so trials, not runs, are the independent units).

The paper gives no alpha, gamma or epsilon; ours are the arguments below, and the sensitivity table
varies them. The paper starts every q at zero, as the main table does; the "beyond the paper" rows
start optimistic (q = 1, the largest reward) and add the other expansion policies.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import stats as scipy_stats

from sb3_hfql.batched import BatchResult, random_starts, run_batch, test_grid

# --- arguments (CleanRL style: all the knobs at the top) ------------------------------------------
parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
parser.add_argument("--quick", action="store_true", help="2 trials x 4 runs x 100 episodes, no sensitivity")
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
# Rule bases of the rows. Hierarchical rows grow from a coarse grid to the budget (the paper does not
# say which grid it starts from): crisp from 2 x 2 cells, triangular from a 3 x 3 grid (a 2 x 2
# triangular grid has four rules that each cover the whole space; see the README's discussion).
RULE_BASES = {
    ("QL", 25): dict(membership="crisp", grid=5),
    ("QL", 100): dict(membership="crisp", grid=10),
    ("FQL", 25): dict(membership="triangular", grid=5),
    ("FQL", 100): dict(membership="triangular", grid=10),
    ("HQL", 25): dict(membership="crisp", grid=2, max_rules=25),
    ("HQL", 100): dict(membership="crisp", grid=2, max_rules=100),
    ("HFQL", 25): dict(membership="triangular", grid=3, max_rules=25),
    ("HFQL", 100): dict(membership="triangular", grid=3, max_rules=100),
}
HIERARCHICAL = dict(expansion_policy="variance", min_samples=5, splits_per_episode=1)
# The "bang-bang" rows: optimistic q, two candidate actions (full push either way; the paper's
# mountain car is solved by pushing along the velocity, braking near the top) and FQL(lambda)
# with replacing traces, so a crisp rule the car stays in for many steps does not overshoot.
BANG_BANG = dict(q_init=1.0, action_centres=[[-1.0, 1.0]], trace_lambda=0.95, trace_kind="replacing")
GOAL_ROW = "HQL ±1 λ td_error"
# Regions of the paper's Figure 6 ("close to the wall" and "near goal"), in position.
WALL_REGION, GOAL_REGION = -1.0, 0.3  # the bang-bang row the sensitivity table and Fig. 6 also show


def bang_bang_specs() -> list[tuple[str, int, dict]]:
    """The rows with BANG_BANG settings: (name, budget, HFQL arguments)."""
    policies = {
        "variance": dict(HIERARCHICAL),
        "td_error": dict(HIERARCHICAL, expansion_policy="td_error"),
        "disagreement": dict(HIERARCHICAL, expansion_policy="disagreement", min_samples=20),
    }
    specs = [
        ("QL ±1 λ", 25, dict(RULE_BASES[("QL", 25)], **BANG_BANG)),
        ("FQL ±1 λ", 25, dict(RULE_BASES[("FQL", 25)], **BANG_BANG)),
    ]
    specs += [
        (f"HQL ±1 λ {name}", 25, dict(RULE_BASES[("HQL", 25)], **BANG_BANG, **policy))
        for name, policy in policies.items()
    ]
    specs.append(
        ("HFQL ±1 λ td_error", 25, dict(RULE_BASES[("HFQL", 25)], **BANG_BANG, **policies["td_error"]))
    )
    return specs


@dataclass
class Row:
    name: str
    rules_budget: int
    kwargs: dict
    result: BatchResult
    trials: int

    def per_trial(self, values: np.ndarray) -> np.ndarray:
        return np.array([np.nanmean(chunk) for chunk in np.split(values, self.trials)])

    def summary(self) -> dict:
        r = self.result
        steps_t = self.per_trial(r.steps)
        done_t = self.per_trial(100.0 * r.completed)
        positive_t = self.per_trial(100.0 * r.positive)
        return {
            "row": self.name,
            "rules_budget": self.rules_budget,
            "steps": float(np.nanmean(r.steps)),
            "steps_ci": interval(steps_t),
            "completed": float(100.0 * r.completed.mean()),
            "completed_ci": interval(done_t),
            "positive": float(100.0 * r.positive.mean()),
            "positive_ci": interval(positive_t),
            "rules": float(r.n_rules.mean()),
            "train_steps_per_run": float(r.env_steps.mean()),
            "seconds": r.seconds,
            "env_steps_per_second": r.steps_per_second,
            "growth": growth_summary(r) if "max_rules" in self.kwargs else None,
            "kwargs": self.kwargs,
        }


def growth_summary(result: BatchResult) -> dict:
    """What growth did: when the budget filled, distinct rules, and where the splits went.

    A run's budget "filled" at the episode of its last split if, at the end, specialise could
    split no more (the budget reached, or no split fits in what is left of it). Split rules are
    the internal nodes; one "touches" the wall region (x <= -1.0) or the goal region
    (x >= 0.3) when its support in position reaches into it.
    """
    model = result.model(0)
    rb = model.policy.rulebase
    scale = (rb.obs_high[0] - rb.obs_low[0]) / rb.lattice_high[0]
    arrays = result.arrays
    distinct, wall, goal, split = [], 0, 0, 0
    for lane in range(result.n_rules.shape[0]):
        n = int(arrays["counts"][lane, 0])
        alive = arrays["alive"][lane, :n] == 1
        centre, width = arrays["centre"][lane, :n], arrays["width"][lane, :n]
        supports = np.concatenate([centre[alive], width[alive]], axis=1)
        distinct.append(len(np.unique(supports, axis=0)))
        inner = (~alive) & (arrays["child_count"][lane, :n] > 0)
        low = rb.obs_low[0] + (centre[inner, 0] - width[inner, 0]) * scale
        high = rb.obs_low[0] + (centre[inner, 0] + width[inner, 0]) * scale
        wall += int((low < WALL_REGION).sum())
        goal += int((high > GOAL_REGION).sum())
        split += int(inner.sum())
    full = result.budget_full
    filled_at = result.last_split[full].astype(float)
    return {
        "filled_share": float(full.mean()),
        "filled_episode_median": float(np.median(filled_at)) if filled_at.size else float("nan"),
        "last_split_median": float(np.median(result.last_split)),
        "first_split_median": float(np.median(result.first_split)),
        "splits": float(result.n_splits.mean()),
        "distinct_rules": float(np.mean(distinct)),
        "wall_share": wall / max(split, 1),
        "goal_share": goal / max(split, 1),
    }


def interval(trial_means: np.ndarray) -> float:
    """Half-width of the 95 % t interval of the mean over trials."""
    values = trial_means[np.isfinite(trial_means)]
    if len(values) < 2:
        return float("nan")
    return float(scipy_stats.t.ppf(0.975, len(values) - 1) * values.std(ddof=1) / np.sqrt(len(values)))


def protocol_inputs(trials: int, runs: int, episodes: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Start states (trials*runs, episodes, 2), shared within a trial, and one seed per run."""
    starts = np.concatenate(
        [np.stack([random_starts(np.random.default_rng([seed, t]), episodes)] * runs) for t in range(trials)]
    )
    seeds = np.arange(trials * runs) + 1000 * seed
    return starts, seeds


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
    return Row(name, budget, kwargs, result, trials)


def fmt(value: float, half: float | None = None, digits: int = 1) -> str:
    if not np.isfinite(value):
        return "n/a"
    text = f"{value:.{digits}f}"
    if half is not None and np.isfinite(half):
        text += f" ± {half:.{digits}f}"
    return text


def main() -> None:
    args = parser.parse_args()
    if args.quick:
        args.trials, args.runs, args.episodes = 2, 4, 100
        args.no_sensitivity = True
    out = args.output_dir
    out.mkdir(parents=True, exist_ok=True)
    suffix = "_quick" if args.quick else ""
    base = dict(learning_rate=args.alpha, gamma=args.gamma)
    starts, seeds = protocol_inputs(args.trials, args.runs, args.episodes, args.seed)

    # Compile once, outside every measured figure.
    tic = time.perf_counter()
    run_batch(
        dict(base, q_init=0.0, **RULE_BASES[("HFQL", 25)], **HIERARCHICAL),
        starts[:2, :3],
        seeds[:2],
        args.epsilon,
        test_grid(2),
    )
    compile_seconds = time.perf_counter() - tic

    # --- Table I, the paper's settings (q starts at zero) ----------------------------------------------
    wall = time.perf_counter()
    rows: list[Row] = []
    for (algorithm, budget), rule_base in RULE_BASES.items():
        kwargs = dict(base, q_init=0.0, **rule_base)
        if "max_rules" in rule_base:
            kwargs.update(HIERARCHICAL)
        rows.append(run_row(algorithm, budget, kwargs, starts, seeds, args, args.trials))
        print(
            f"{algorithm:5s} {budget:4d}: {rows[-1].summary()['steps']:.1f} steps, "
            f"{rows[-1].summary()['completed']:.1f} %",
            flush=True,
        )
    protocol_seconds = time.perf_counter() - wall
    engine_seconds = sum(row.result.seconds for row in rows)
    train_steps = sum(int(row.result.env_steps.sum()) for row in rows)

    # --- Beyond the paper: optimistic start and the other expansion policies ---------------------------
    beyond: list[Row] = []
    beyond_specs = [
        ("QL q=1", 25, dict(RULE_BASES[("QL", 25)], q_init=1.0)),
        ("FQL q=1", 25, dict(RULE_BASES[("FQL", 25)], q_init=1.0)),
        ("HQL q=1 variance", 25, dict(RULE_BASES[("HQL", 25)], q_init=1.0, **HIERARCHICAL)),
        (
            "HQL q=1 td_error",
            25,
            dict(RULE_BASES[("HQL", 25)], q_init=1.0, **dict(HIERARCHICAL, expansion_policy="td_error")),
        ),
        (
            "HQL q=1 disagreement",
            25,
            dict(
                RULE_BASES[("HQL", 25)],
                q_init=1.0,
                **dict(HIERARCHICAL, expansion_policy="disagreement", min_samples=20),
            ),
        ),
        ("HFQL q=1 variance", 25, dict(RULE_BASES[("HFQL", 25)], q_init=1.0, **HIERARCHICAL)),
        (
            "HFQL q=1 td_error",
            25,
            dict(RULE_BASES[("HFQL", 25)], q_init=1.0, **dict(HIERARCHICAL, expansion_policy="td_error")),
        ),
        (
            "HFQL q=1 disagreement",
            25,
            dict(RULE_BASES[("HFQL", 25)], q_init=1.0, **dict(HIERARCHICAL, expansion_policy="disagreement")),
        ),
        ("FQL q=1", 100, dict(RULE_BASES[("FQL", 100)], q_init=1.0)),
        (
            "HFQL q=1 disagreement",
            100,
            dict(
                RULE_BASES[("HFQL", 100)], q_init=1.0, **dict(HIERARCHICAL, expansion_policy="disagreement")
            ),
        ),
        *bang_bang_specs(),
    ]
    for name, budget, rule_base in beyond_specs:
        beyond.append(run_row(name, budget, dict(base, **rule_base), starts, seeds, args, args.trials))
        print(
            f"{name:24s} {budget:4d}: {beyond[-1].summary()['steps']:.1f} steps, "
            f"{beyond[-1].summary()['completed']:.1f} %",
            flush=True,
        )

    # --- Sensitivity: alpha, gamma, epsilon one at a time, on two rows, fewer trials ------------------
    sensitivity = []
    if not args.no_sensitivity:
        s_trials, s_runs = 3, 10
        s_starts, s_seeds = protocol_inputs(s_trials, s_runs, args.episodes, args.seed + 1)
        grid_values = {"alpha": [0.05, 0.1, 0.3], "gamma": [0.95, 0.98, 0.99], "epsilon": [0.05, 0.1, 0.2]}
        subjects = [
            ("FQL 25", dict(RULE_BASES[("FQL", 25)], q_init=0.0)),
            ("HQL 25", dict(RULE_BASES[("HQL", 25)], q_init=0.0, **HIERARCHICAL)),
            *[(f"{name} {budget}", spec) for name, budget, spec in bang_bang_specs() if name == GOAL_ROW],
        ]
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
                        f"{summary['completed']:.1f} %",
                        flush=True,
                    )

    # --- Figures 4-6 ------------------------------------------------------------------------------------
    figures = []
    if not args.no_figures:
        figures = make_figures(args, base, starts, seeds, rows, beyond, out, suffix)

    timing = dict(
        compile_seconds=compile_seconds,
        protocol_seconds=protocol_seconds,
        engine_seconds=engine_seconds,
        train_steps=train_steps,
    )
    write_report(args, rows, beyond, sensitivity, figures, out, suffix, timing)


def make_figures(args, base, starts, seeds, rows, beyond, out, suffix) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sb3_hfql.plotting import plot_partition, plot_value

    names = {"input_names": ["position", "velocity"]}
    written = []
    by_key = {(row.name, row.rules_budget): row for row in rows}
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
    for row in beyond:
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
    axes[1].set(xlabel="episode", ylabel="% of test points completed", title="Fig. 5: completion")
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


def write_report(args, rows, beyond, sensitivity, figures, out, suffix, timing: dict) -> None:
    """table1.md and table1.json; timing: compile/protocol/engine seconds and training env steps."""
    compile_seconds, protocol_seconds = timing["compile_seconds"], timing["protocol_seconds"]
    engine_seconds, train_steps = timing["engine_seconds"], timing["train_steps"]
    command = "python benchmarks/paper_table1.py" + (" --quick" if args.quick else "")
    lines = [
        "# Table I of Waldock, Carse & Melhuish (2005), reproduced",
        "",
        f"Command: `{command}` (seed {args.seed}). {args.trials} trials x {args.runs} runs x "
        f"{args.episodes} episodes per row; alpha = {args.alpha}, gamma = {args.gamma}, "
        f"epsilon = {args.epsilon} per rule, candidate actions -1, 0, +1.",
        "",
        "Definitions: test points are the centres of a 10 x 10 grid of cells over position [-1.2, 0.5] x "
        f"velocity [-0.07, 0.07]; each greedy test run is capped at {args.test_max_steps} steps. *Steps* is "
        "the mean number of steps to the goal over the test points that reach it; *% completed* is the share "
        "that reach it (a positive reward). Each figure is the mean over all runs of the row; ± is the 95 % "
        "t interval over the trial means.",
        "",
        "## The paper's settings (every q starts at 0)",
        "",
        "| Algorithm | Rules (budget) | Rules (mean) | Steps (ours) | Steps (paper) | % completed (ours) | % completed (paper) |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        s = row.summary()
        paper_steps, paper_done = PAPER[(row.name, row.rules_budget)]
        lines.append(
            f"| {row.name} | {row.rules_budget} | {s['rules']:.1f} | {fmt(s['steps'], s['steps_ci'])} | "
            f"{paper_steps:.2f} | {fmt(s['completed'], s['completed_ci'])} | {paper_done:.1f} |"
        )
    lines += [
        "",
        f"Wall-clock of these {len(rows)} rows: {protocol_seconds:.0f} s on this machine (2 cores), after "
        f"{compile_seconds:.0f} s of one-off numba compilation; {train_steps / 1e6:.0f} million training "
        f"env steps at {train_steps / max(engine_seconds, 1e-9) / 1e6:.1f} million env steps per second "
        "(training only; the greedy tests come on top).",
        "",
        "## Beyond the paper: optimistic start, other expansion policies, bang-bang candidates",
        "",
        "q=1 rows start every q at 1 (the largest reward) with the paper's three candidates. "
        "*±1 λ* rows also take two candidates (-1, +1: full push either way), start at q=1 and learn "
        'with FQL(λ), λ = 0.95, replacing traces (`trace_kind="replacing"`). Same alpha, gamma, '
        "epsilon and protocol as above.",
        "",
        "| Row | Rules (budget) | Rules (mean) | Steps | % completed |",
        "|---|---|---|---|---|",
    ]
    for row in beyond:
        s = row.summary()
        lines.append(
            f"| {row.name} | {row.rules_budget} | {s['rules']:.1f} | {fmt(s['steps'], s['steps_ci'])} | "
            f"{fmt(s['completed'], s['completed_ci'])} |"
        )
    goal = [r for r in beyond if r.rules_budget == 25 and r.name.startswith("H")]
    best = max(goal, key=lambda r: (r.summary()["completed"] >= 90, -r.summary()["steps"])) if goal else None
    if best is not None:
        s = best.summary()
        met = s["completed"] >= 90 and s["steps"] <= 65
        lines += [
            "",
            f"Goal (hierarchical, 25 rules: >= 90 % completed in <= 65 steps): **{'met' if met else 'not met'}**. "
            f"Best hierarchical 25-rule row: {best.name}, {s['completed']:.1f} % in {s['steps']:.1f} steps.",
        ]
    if sensitivity:
        lines += [
            "",
            "## Sensitivity (3 trials x 10 runs, one knob varied at a time)",
            "",
            "FQL 25 and HQL 25 with the paper's settings (q starts at 0); the bang-bang HQL row with its own.",
            "",
            "| Row | Knob | Value | Steps | % completed |",
            "|---|---|---|---|---|",
        ]
        for s in sensitivity:
            lines.append(
                f"| {s['row']} | {s['knob']} | {s['value']} | {fmt(s['steps'], s['steps_ci'])} | "
                f"{fmt(s['completed'], s['completed_ci'])} |"
            )
    if figures:
        lines += ["", "## Figures", ""] + [f"![{name}]({name})" for name in figures]
    (out / f"table1{suffix}.md").write_text("\n".join(lines) + "\n")
    raw = {
        "args": {k: str(v) for k, v in vars(args).items()},
        "paper_rows": [r.summary() for r in rows],
        "beyond_rows": [r.summary() for r in beyond],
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
