"""The paper's protocol (section V, Table I), shared by the scripts that run it: the rule bases of
its rows, the start states and seeds of its trials, a row's result and its summary.

Imported by benchmarks/paper_table1.py and benchmarks/growth_tuning.py (no script imports another).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from harness import interval95

from sb3_hfql.batched import BatchResult, random_starts

# The grids the hierarchical rows grow from (the paper gives none; ours, chosen on seed 1 by
# growth_tuning.py). Crisp rows start from 2 x 2 cells. A triangular grid with an even number of sets
# per input puts no rule at velocity 0, where the car's best push flips sign; 4 x 4 and 6 x 6 do.
START_GRID = {("HQL", 25): 2, ("HQL", 100): 2, ("HFQL", 25): 4, ("HFQL", 100): 6}
# The paper's update, FQL without traces, pinned on the uniform rows: since 0.3 HFQL's own uniform
# grid over two inputs defaults to lambda 0.95 traces (sb3_hfql.config.SCALED_DEFAULTS); the grown
# rows' default is the paper's.
PAPER_UPDATE = dict(trace_lambda=0.0)
RULE_BASES = {
    ("QL", 25): dict(membership="crisp", grid=5, **PAPER_UPDATE),
    ("QL", 100): dict(membership="crisp", grid=10, **PAPER_UPDATE),
    ("FQL", 25): dict(membership="triangular", grid=5, **PAPER_UPDATE),
    ("FQL", 100): dict(membership="triangular", grid=10, **PAPER_UPDATE),
    ("HQL", 25): dict(membership="crisp", grid=START_GRID[("HQL", 25)], max_rules=25),
    ("HQL", 100): dict(membership="crisp", grid=START_GRID[("HQL", 100)], max_rules=100),
    ("HFQL", 25): dict(membership="triangular", grid=START_GRID[("HFQL", 25)], max_rules=25),
    ("HFQL", 100): dict(membership="triangular", grid=START_GRID[("HFQL", 100)], max_rules=100),
}
# The growth settings of HFQL's constructor: (value before issue 10, the paper's reading plus our
# old choices; the alternative an ablation row tries where the default kept the old value).
GROWTH_OPTIONS = {
    "expansion_policy": ("variance", "td_error"),
    "min_samples": (5, 50),
    "split_maturity": (False, True),
    "split_margin": (0.0, 2.0),
    "split_interval": (1, 20),
    "split_timing": ("episode", "step"),
    "split_geometry": ("bspline", "replace"),
    "split_dims": ("auto", "action"),
    "raw_score_window": (None, 200),
}
GROWTH_ARGUMENTS = tuple(GROWTH_OPTIONS)
OLD_GROWTH = {name: old for name, (old, _) in GROWTH_OPTIONS.items()}
# The "bang-bang" rows: optimistic q, two candidate actions (full push either way; the paper's
# mountain car is solved by pushing along the velocity, braking near the top) and FQL(lambda)
# with replacing traces, so a crisp rule the car stays in for many steps does not overshoot.
BANG_BANG = dict(q_init=1.0, action_centres=[[-1.0, 1.0]], trace_lambda=0.95, trace_kind="replacing")
# Regions of the paper's Figure 6 ("close to the wall" and "near goal"), in position.
WALL_REGION, GOAL_REGION = -1.0, 0.3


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
            "growth": growth_summary(r) if self.kwargs.get("max_rules") else None,
            "per_trial": {
                "steps": steps_t.tolist(),
                "completed": done_t.tolist(),
                "positive": positive_t.tolist(),
            },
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
    """Half-width of the 95 % t interval of the mean over trials (harness.interval95)."""
    return interval95(trial_means)[1]


def protocol_inputs(trials: int, runs: int, episodes: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Start states (trials*runs, episodes, 2), shared within a trial, and one seed per run."""
    starts = np.concatenate(
        [np.stack([random_starts(np.random.default_rng([seed, t]), episodes)] * runs) for t in range(trials)]
    )
    seeds = np.arange(trials * runs) + 1000 * seed
    return starts, seeds


def fmt(value: float, half: float | None = None, digits: int = 1) -> str:
    if value is None or not np.isfinite(value):
        return "n/a"
    text = f"{value:.{digits}f}"
    if half is not None and np.isfinite(half):
        text += f" ± {half:.{digits}f}"
    return text
