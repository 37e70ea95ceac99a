"""Where a learning step's time goes: nanoseconds per match set and per step, by rule base.

Run:
    .venv/bin/python benchmarks/kernel_costs.py           # writes benchmarks/results/kernel_costs.md
    .venv/bin/python benchmarks/kernel_costs.py --quick   # a smoke, seconds

Each rule base is first trained by the batched engine for --episodes episodes of the paper's
protocol (so hierarchical ones have grown to their budget), then timed on one core:

- *match set*: ``find_match_set`` on --points random states (uniform over the state space);
- *step*: a training episode loop (``run_episode``: match set, action choice, env step, update)
  from the protocol's start states, per env step.

The loops call the same compiled kernels as ``HFQL.learn`` and ``sb3_hfql.batched``; each is run
once before timing, so compilation is excluded. Medians of --repeats timings.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numba
import numpy as np
from harness import write_report

from sb3_hfql.batched import random_starts, run_batch, run_episode, test_grid
from sb3_hfql.learning.kernels import HOT, find_match_set

parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
parser.add_argument("--quick", action="store_true", help="fewer points, episodes and repeats")
parser.add_argument("--points", type=int, default=200_000)
parser.add_argument("--episodes", type=int, default=500, help="training episodes before timing")
parser.add_argument("--timed-episodes", type=int, default=50)
parser.add_argument("--repeats", type=int, default=3)
parser.add_argument("--output-dir", type=Path, default=Path(__file__).parent / "results")

COMMON = dict(q_init=0.0, learning_rate=0.1, gamma=0.98, trace_lambda=0.0)  # the paper's update
GROWN = dict(expansion_policy="variance", min_samples=5)
RULE_BASES = {
    "QL 100 (crisp 10 x 10)": dict(membership="crisp", grid=10),
    "HQL 100 (crisp, grown)": dict(membership="crisp", grid=2, max_rules=100, **GROWN),
    "FQL 100 (triangular 10 x 10)": dict(membership="triangular", grid=10),
    "HFQL 25 (triangular, grown)": dict(membership="triangular", grid=3, max_rules=25, **GROWN),
    "HFQL 100 (triangular, grown)": dict(membership="triangular", grid=3, max_rules=100, **GROWN),
}


@numba.njit(**HOT)
def _match_sets(points, rulebase, ws, rules, mu):
    total = 0
    for i in range(points.shape[0]):
        total += find_match_set(points[i], rulebase, ws, rules, mu)
    return total


@numba.njit(**HOT)
def _episodes(
    rulebase, learner, ws, settings, centres, starts, epsilon, obs, next_obs, action, growth, replay
):
    steps = 0
    for e in range(starts.shape[0]):
        steps += run_episode(
            rulebase,
            learner,
            ws,
            settings,
            centres,
            starts[e],
            0.1,
            epsilon,
            10_000,
            obs,
            next_obs,
            action,
            growth,
            False,
            replay,
        )
    return steps


def measure(name: str, kwargs: dict, args) -> dict:
    starts = random_starts(np.random.default_rng(0), args.episodes)[None]
    trained = run_batch(dict(COMMON, **kwargs), starts, np.array([0]), 0.1, test_grid(2)).model(0)
    policy = trained.policy
    ws = trained._workspace_for(1)
    rng = np.random.default_rng(1)
    low, high = policy.obs_low.numpy(), policy.obs_high.numpy()
    points = rng.uniform(low, high, size=(args.points, len(low)))
    timed_starts = random_starts(rng, args.timed_episodes)
    obs, next_obs, action = np.zeros(2), np.zeros(2), np.zeros(policy.centres_np.shape[1])
    call = (policy.rulebase, policy.learner, ws, trained.kernel_settings, policy.centres_np)
    replay = None  # off, as the engine passes it

    _match_sets(points[:10], policy.rulebase, ws, ws.m1_rules[0], ws.m1_mu[0])  # compile
    _episodes(*call, timed_starts[:1], 0.1, obs, next_obs, action, trained.expansion_settings, replay)
    match_ns, step_ns, sizes, steps = [], [], 0, 0
    for _ in range(args.repeats):
        tic = time.perf_counter()
        sizes = _match_sets(points, policy.rulebase, ws, ws.m1_rules[0], ws.m1_mu[0])
        match_ns.append((time.perf_counter() - tic) / len(points) * 1e9)
        tic = time.perf_counter()
        steps = _episodes(*call, timed_starts, 0.1, obs, next_obs, action, trained.expansion_settings, replay)
        step_ns.append((time.perf_counter() - tic) / steps * 1e9)
    row = dict(
        rule_base=name,
        rules=int(trained.n_rules),
        nodes=int(policy.rulebase.counts[0]),
        mean_match_set=sizes / len(points),
        match_set_ns=float(np.median(match_ns)),
        step_ns=float(np.median(step_ns)),
        timed_steps=int(steps),
    )
    print(
        f"{name:30s} {row['rules']:4d} rules, match set {row['mean_match_set']:.2f} rules "
        f"{row['match_set_ns']:.0f} ns, step {row['step_ns']:.0f} ns",
        flush=True,
    )
    return row


def main() -> None:
    args = parser.parse_args()
    if args.quick:
        args.points, args.episodes, args.timed_episodes, args.repeats = 20_000, 60, 5, 1
    suffix = "_quick" if args.quick else ""
    rows = [measure(name, kwargs, args) for name, kwargs in RULE_BASES.items()]
    command = "python benchmarks/kernel_costs.py" + (" --quick" if args.quick else "")
    lines = [
        "# Kernel costs per match set and per learning step (one core)",
        "",
        f"Command: `{command}`. Rule bases trained for {args.episodes} episodes of the paper's mountain car "
        f"(alpha 0.1, gamma 0.98, epsilon 0.1, q starts at 0), then timed: match sets on {args.points:,} "
        f"uniform random states, steps over {args.timed_episodes} training episodes; medians of "
        f"{args.repeats}. The machine is shared: compare rows, not absolute nanoseconds.",
        "",
        "| Rule base | Rules | Nodes | Rules per match set | Match set (ns) | Step (ns) |",
        "|---|---|---|---|---|---|",
    ]
    lines += [
        f"| {r['rule_base']} | {r['rules']} | {r['nodes']} | {r['mean_match_set']:.2f} | "
        f"{r['match_set_ns']:.0f} | {r['step_ns']:.0f} |"
        for r in rows
    ]
    write_report(args.output_dir, f"kernel_costs{suffix}", lines, args, rows)


if __name__ == "__main__":
    main()
