"""Reference policies for the paper's mountain car: how many steps the best policies need.

Run:
    .venv/bin/python benchmarks/reference_policies.py           # 301 x 301 grid (about a minute)
    .venv/bin/python benchmarks/reference_policies.py --quick   # 61 x 61 grid, CI smoke

Scores each policy with the measures of ``paper_table1.py`` (greedy runs from the 100 test
points, capped at --test-max-steps): mean steps over the points that reach the goal, and the
share that reach it. The policies:

- *push along the velocity*: a = +1 if v >= 0 else -1, which needs two crisp rules;
- *minimum time*: value iteration with reward 1 at the goal and nothing else, for the
  policy that reaches the goal soonest (the paper's "about 49 steps");
- *the paper's reward*: value iteration with the env's own reward (1 - |v| / 0.07 on arrival,
  -1 at the left wall), for the policy a learner maximising the discounted return aims at.

Value iteration runs on a regular grid over position x velocity with bilinear interpolation
of the value between grid nodes and the three actions -1, 0, +1.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numba
import numpy as np
from harness import write_report
from sb3_hfql.envs.mountain_car import POSITION_HIGH, POSITION_LOW, VELOCITY_LIMIT, mountain_car_step

from sb3_hfql.batched import test_grid

parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
parser.add_argument("--quick", action="store_true", help="a 61 x 61 grid and 200 sweeps")
parser.add_argument("--nodes", type=int, default=301, help="grid nodes per input")
parser.add_argument("--sweeps", type=int, default=600, help="value-iteration sweeps")
parser.add_argument("--gammas", default="0.95,0.98,0.99", help="discounts of the paper's-reward policy")
parser.add_argument("--test-max-steps", type=int, default=1000)
parser.add_argument("--output-dir", type=Path, default=Path(__file__).parent / "results")

ACTIONS = (-1.0, 0.0, 1.0)
VELOCITY_SPAN = 2.0 * VELOCITY_LIMIT
POSITION_SPAN = POSITION_HIGH - POSITION_LOW


@numba.njit(cache=True)
def interpolate(values, position, velocity):
    """Bilinear interpolation of a (N, N) table over position x velocity."""
    n = values.shape[0]
    x = (position - POSITION_LOW) / POSITION_SPAN * (n - 1)
    y = (velocity + VELOCITY_LIMIT) / VELOCITY_SPAN * (n - 1)
    x = min(max(x, 0.0), n - 1 - 1e-9)
    y = min(max(y, 0.0), n - 1 - 1e-9)
    i, j = int(x), int(y)
    fx, fy = x - i, y - j
    return (
        values[i, j] * (1 - fx) * (1 - fy)
        + values[i + 1, j] * fx * (1 - fy)
        + values[i, j + 1] * (1 - fx) * fy
        + values[i + 1, j + 1] * fx * fy
    )


@numba.njit(cache=True)
def backup(values, position, velocity, gamma, minimum_time):
    """(best value, best action) of one Bellman backup at a state."""
    best, best_action = -np.inf, 0.0
    for a in (-1.0, 0.0, 1.0):
        p2, v2, reward, terminated = mountain_car_step(position, velocity, a)
        if minimum_time:
            reward = 1.0 if terminated else 0.0
        value = reward + (0.0 if terminated else gamma * interpolate(values, p2, v2))
        if value > best:
            best, best_action = value, a
    return best, best_action


@numba.njit(cache=True)
def value_iteration(n, sweeps, gamma, minimum_time):
    positions = np.linspace(POSITION_LOW, POSITION_HIGH, n)
    velocities = np.linspace(-VELOCITY_LIMIT, VELOCITY_LIMIT, n)
    values = np.zeros((n, n))
    for _ in range(sweeps):
        new = np.empty((n, n))
        for i in range(n):
            for j in range(n):
                new[i, j] = backup(values, positions[i], velocities[j], gamma, minimum_time)[0]
        values = new
    return values


@numba.njit(cache=True)
def greedy_test(values, gamma, minimum_time, along_velocity, points, max_steps):
    """(mean steps of the runs that reach the goal, fraction reaching it) from each test point."""
    reached, total = 0, 0
    for k in range(points.shape[0]):
        position, velocity = points[k, 0], points[k, 1]
        for step in range(max_steps):
            if along_velocity:
                action = 1.0 if velocity >= 0.0 else -1.0
            else:
                action = backup(values, position, velocity, gamma, minimum_time)[1]
            position, velocity, _, terminated = mountain_car_step(position, velocity, action)
            if terminated:
                reached += 1
                total += step + 1
                break
    return (total / reached if reached else np.nan), reached / points.shape[0]


def main() -> None:
    args = parser.parse_args()
    if args.quick:
        args.nodes, args.sweeps = 61, 200
    suffix = "_quick" if args.quick else ""
    points = test_grid(10)
    rows = []

    def score(name, values, gamma, minimum_time, along_velocity, seconds):
        steps, done = greedy_test(values, gamma, minimum_time, along_velocity, points, args.test_max_steps)
        rows.append(dict(policy=name, steps=float(steps), completed=100.0 * float(done), seconds=seconds))
        print(f"{name:40s} {steps:6.1f} steps {100 * done:5.1f} %  ({seconds:.1f} s)", flush=True)

    empty = np.zeros((2, 2))
    score("push along the velocity", empty, 0.0, False, True, 0.0)
    for minimum_time, gammas in [(True, [0.99]), (False, [float(g) for g in args.gammas.split(",")])]:
        for gamma in gammas:
            tic = time.perf_counter()
            values = value_iteration(args.nodes, args.sweeps, gamma, minimum_time)
            name = "minimum time" if minimum_time else f"the paper's reward, gamma {gamma}"
            score(name, values, gamma, minimum_time, False, time.perf_counter() - tic)

    command = "python benchmarks/reference_policies.py" + (" --quick" if args.quick else "")
    lines = [
        "# Reference policies on the paper's mountain car",
        "",
        f"Command: `{command}`. Value iteration on a {args.nodes} x {args.nodes} grid, {args.sweeps} sweeps, "
        f"actions -1, 0, +1; greedy runs from the 100 test points of `paper_table1.py`, capped at "
        f"{args.test_max_steps} steps. The minimum-time policy's value is gamma^steps of a reward of 1 at "
        "the goal, so its gamma only sets the numerical resolution.",
        "",
        "| Policy | Steps | % completed |",
        "|---|---|---|",
    ]
    lines += [f"| {r['policy']} | {r['steps']:.1f} | {r['completed']:.1f} |" for r in rows]
    write_report(args.output_dir, f"reference_policies{suffix}", lines, args, rows)


if __name__ == "__main__":
    main()
