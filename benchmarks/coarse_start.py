"""Growth from a coarse start (2 sets per input) on the paper's mountain car: which settings reach the goal.

Run (what ``results/coarse_start.md`` came from):

    python benchmarks/coarse_start.py                  # round 1 (choose: training seeds 1, 2, 3)
    python benchmarks/coarse_start.py --stem coarse_start_round2 --only "NAME;NAME;..."   # rounds 2, 3
    python benchmarks/coarse_start.py --verify NAME    # check one row on seeds 0, 4, 5

(each report's first line quotes the exact command.)

Each row trains ``HFQL("sb3_hfql/PaperMountainCar-v0", variant="HFQL", grid=2, ...)`` (or the
row's own settings) with ``HFQL.learn`` and tests the greedy policy as
``examples/hierarchical_rule_base.py`` does: 20 starts, each capped at 1,000 steps, counting
those that reach the goal. The example reports training seed 0 with its starts drawn from env
seed 0; the rows are chosen on training seeds 1-3 with starts from env seed 500 (``--verify``:
the example's starts, env seed 0, on seeds 0, 4 and 5, which the choice never saw).
``--quick``: two rows, one seed, 2,000 steps (CI smoke) into a temporary folder.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from harness import write_report

RESULTS = Path(__file__).resolve().parent / "results"
ENV_ID = "sb3_hfql/PaperMountainCar-v0"
BASE: dict[str, Any] = dict(variant="HFQL", grid=2, gamma=0.98, q_init=1.0)
# Row keys that set the training env (gym.make), not HFQL.
ENV_KEYS = ("max_episode_steps",)
CHOICE_SEEDS = (1, 2, 3)
VERIFY_SEEDS = (0, 4, 5)
CHOICE_EVAL_SEED = 500
EXAMPLE_EVAL_SEED = 0

# name -> (settings over BASE, env steps)
ROWS: dict[str, tuple[dict[str, Any], int]] = {
    "example grid 3": (dict(grid=3, max_rules=25), 50_000),
    "grid 2, 25 rules": (dict(max_rules=25), 50_000),
    "grid 2, 25 rules, td_error": (dict(max_rules=25, expansion_policy="td_error"), 50_000),
    "grid 2, 25 rules, every 20 episodes": (dict(max_rules=25, split_interval=20), 50_000),
    "grid 2, 25 rules, maturity": (dict(max_rules=25, split_maturity=True), 50_000),
    "grid 2, 25 rules, lambda 0.9": (dict(max_rules=25, trace_lambda=0.9), 50_000),
    "grid 2, 49 rules": (dict(max_rules=49), 50_000),
    "grid 2, 100 rules": (dict(max_rules=100), 50_000),
    "grid 2, 100 rules, td_error": (dict(max_rules=100, expansion_policy="td_error"), 50_000),
    "grid 2, 100 rules, every 10 episodes": (dict(max_rules=100, split_interval=10), 50_000),
    "grid 2, 100 rules, lambda 0.9": (dict(max_rules=100, trace_lambda=0.9), 50_000),
    "grid 2, 100 rules, widest": (dict(max_rules=100, split_dims="widest"), 50_000),
    "grid 2, 100 rules, step timing": (dict(max_rules=100, split_timing="step"), 50_000),
    "HQL grid 2, 100 rules": (dict(variant="HQL", max_rules=100), 50_000),
    "HQL grid 2, 100 rules, lambda 0.9": (dict(variant="HQL", max_rules=100, trace_lambda=0.9), 50_000),
    "grid 2, 100 rules, 100k steps": (dict(max_rules=100), 100_000),
    # Round 2 (python benchmarks/coarse_start.py --stem coarse_start_round2 --only ...): growth splits
    # at episode starts, and from 2 x 2 sets the car rarely reaches the goal, so an episode runs to
    # the env's 10,000-step limit and 50k steps give few episodes, hence few splits (seed 3 above
    # stops at 15-31 rules). Training episodes capped at 1,000 steps (the test's cap) give more.
    "1k-step episodes, 25 rules": (dict(max_rules=25, max_episode_steps=1_000), 50_000),
    "1k-step episodes, 100 rules": (dict(max_rules=100, max_episode_steps=1_000), 50_000),
    "1k-step episodes, 100 rules, widest": (
        dict(max_rules=100, split_dims="widest", max_episode_steps=1_000),
        50_000,
    ),
    "1k-step episodes, 100 rules, td_error": (
        dict(max_rules=100, expansion_policy="td_error", max_episode_steps=1_000),
        50_000,
    ),
    "1k-step episodes, 100 rules, lambda 0.9": (
        dict(max_rules=100, trace_lambda=0.9, max_episode_steps=1_000),
        50_000,
    ),
    "500-step episodes, 100 rules": (dict(max_rules=100, max_episode_steps=500), 50_000),
    "1k-step episodes, HQL 100 rules, lambda 0.9": (
        dict(variant="HQL", max_rules=100, trace_lambda=0.9, max_episode_steps=1_000),
        50_000,
    ),
    # Round 3 (--stem coarse_start_round3): 1,000-step episodes fill the budget within 50k steps;
    # more steps to learn on the grown rule base, and slower growth.
    "1k-step episodes, 100 rules, 100k steps": (dict(max_rules=100, max_episode_steps=1_000), 100_000),
    "1k-step episodes, 25 rules, 100k steps": (dict(max_rules=25, max_episode_steps=1_000), 100_000),
    "1k-step episodes, 100 rules, every 2 episodes, 100k steps": (
        dict(max_rules=100, split_interval=2, max_episode_steps=1_000),
        100_000,
    ),
    "1k-step episodes, 100 rules, td_error, 100k steps": (
        dict(max_rules=100, expansion_policy="td_error", max_episode_steps=1_000),
        100_000,
    ),
    "1k-step episodes, 100 rules, maturity, 100k steps": (
        dict(max_rules=100, split_maturity=True, max_episode_steps=1_000),
        100_000,
    ),
}


# What the script runs without --only: the first round (results/coarse_start.md).
ROUND_1 = list(ROWS)[: list(ROWS).index("grid 2, 100 rules, 100k steps") + 1]


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--only", default=None, help='row names separated by ";" (default: all)')
    parser.add_argument("--verify", default=None, metavar="NAME", help="run one row on seeds 0, 4, 5")
    parser.add_argument("--quick", action="store_true", help="two rows, one seed, 2,000 steps (CI smoke)")
    parser.add_argument("--out-dir", type=Path, default=RESULTS)
    parser.add_argument("--stem", default=None, help="report name (default coarse_start[_verify])")
    args = parser.parse_args(argv)
    names = (
        [args.verify]
        if args.verify
        else ([n.strip() for n in args.only.split(";")] if args.only else ROUND_1)
    )
    unknown = [name for name in names if name not in ROWS]
    if unknown:
        parser.error(f"unknown row(s) {unknown}; the rows are {list(ROWS)}")
    args.names = names
    return args


def one_run(settings: dict[str, Any], steps: int, seed: int, eval_seed: int) -> dict[str, Any]:
    import gymnasium as gym
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor

    from sb3_hfql import HFQL

    params = {**BASE, **settings}
    env_kwargs = {key: params.pop(key) for key in ENV_KEYS if key in params}
    started = time.perf_counter()
    model = HFQL("FuzzyPolicy", gym.make(ENV_ID, **env_kwargs), seed=seed, **params)
    rules_before = int(model.n_rules)
    model.learn(steps)
    seconds = time.perf_counter() - started
    env = Monitor(gym.make(ENV_ID, max_episode_steps=1_000))
    env.reset(seed=eval_seed)
    _, lengths = evaluate_policy(model, env, n_eval_episodes=20, return_episode_rewards=True)
    env.close()
    return dict(
        seed=seed,
        reached=int(sum(length < 1_000 for length in lengths)),
        rules_before=rules_before,
        rules=int(model.n_rules),
        seconds=seconds,
    )


def main(argv: list[str] | None = None) -> list[dict]:
    args = parse_args(argv)
    seeds, eval_seed = (VERIFY_SEEDS, EXAMPLE_EVAL_SEED) if args.verify else (CHOICE_SEEDS, CHOICE_EVAL_SEED)
    names = args.names
    if args.quick:
        names, seeds = names[:2], seeds[:1]
        args.out_dir = Path(tempfile.mkdtemp(prefix="coarse_start_"))
    rows = []
    for name in names:
        settings, steps = ROWS[name]
        if args.quick:
            steps = 2_000
        runs = [one_run(settings, steps, seed, eval_seed) for seed in seeds]
        row = dict(name=name, settings={**BASE, **settings}, steps=steps, runs=runs)
        rows.append(row)
        print(
            f"{name}: reached {[r['reached'] for r in runs]} of 20, rules {[r['rules'] for r in runs]}, "
            f"{[round(r['seconds'], 1) for r in runs]} s",
            file=sys.stderr,
            flush=True,
        )
    stem = args.stem or ("coarse_start_verify" if args.verify else "coarse_start")
    command = "python benchmarks/coarse_start.py" + (f' --verify "{args.verify}"' if args.verify else "")
    if args.stem:
        command += f" --stem {args.stem}"
    if args.only and not args.verify:
        command += f' --only "{args.only}"'
    lines = [
        f"# Growth from a coarse start on the paper's mountain car ({'verification' if args.verify else 'choice'})",
        "",
        f"Command: `{command}`. Training seeds {list(seeds)}; each greedy policy tested from 20 starts drawn "
        f"from env seed {eval_seed} (capped at 1,000 steps), as examples/hierarchical_rule_base.py tests. "
        f"Base settings `{BASE}`; time: construction and training, wall-clock on a shared machine.",
        "",
        "| row | settings over the base | steps | reached the goal (of 20), per seed | rules (start -> end) | seconds |",
        "|---|---|---|---|---|---|",
    ]
    for row in rows:
        runs = row["runs"]
        extra = {k: v for k, v in row["settings"].items() if BASE.get(k, object()) != v}
        lines.append(
            f"| {row['name']} | `{extra}` | {row['steps']:,} | {', '.join(str(r['reached']) for r in runs)} "
            f"(min {min(r['reached'] for r in runs)}) | "
            + ", ".join(f"{r['rules_before']} -> {r['rules']}" for r in runs)
            + " | "
            + ", ".join(f"{r['seconds']:.1f}" for r in runs)
            + " |"
        )
    write_report(args.out_dir, stem, lines, args, rows)
    print("\n".join(lines), file=sys.stderr)
    return rows


if __name__ == "__main__":
    main()
