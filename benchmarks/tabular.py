"""HFQL's QL (a crisp table over a Discrete observation) against plain tabular Q-learning in numpy.

Tasks: FrozenLake-v1 4x4 and 8x8 (slippery), Taxi-v4 and CliffWalking-v1 (200 steps an episode:
the registered env has no time limit, and a greedy policy that walks into a wall never ends).
Both learners run the same env steps with the same alpha, gamma, initial q and epsilon schedule
(SB3's linear schedule: from ``eps_initial`` to ``eps_final`` over the first ``eps_fraction`` of
the steps), on training seeds 100-104; each trained table is then run greedily for
``EVAL_EPISODES`` episodes on held-out env seeds (``tasks.TABULAR_EVAL_SEED_BASE + k``), the same for both.

The reference is :func:`reference_q_learning`: the textbook loop on one ``gym.make`` env. HFQL
learns through SB3's usual path: ``make_vec_env`` (a DummyVecEnv of Monitor-wrapped envs, with 1
or ``VEC_ENVS`` envs) and ``HFQL.learn``. Wall-clock and CPU seconds cover building the env(s)
and the learner and training, not the evaluation; numba's compilation is excluded (every task is
learned once, briefly, before anything is timed).

    python benchmarks/tabular.py            # the full run: results/tabular.md and .json
    python benchmarks/tabular.py --quick    # seconds: a smoke test (tests/test_benchmarks_smoke.py)
"""

from __future__ import annotations

import argparse
import json
import pathlib
import platform
import time
from collections.abc import Callable
from dataclasses import asdict
from typing import Any

import numpy as np
from harness import interval95
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.utils import LinearSchedule
from tasks import OUT_DIR as RESULTS
from tasks import TABULAR_EVAL_EPISODES as EVAL_EPISODES
from tasks import TABULAR_SEEDS as SEEDS
from tasks import TABULAR_TASKS as TASKS
from tasks import TabularTask as Task
from tasks import evaluate_table as evaluate

from sb3_hfql import HFQL

VEC_ENVS = 8
LEARNERS = ("reference", "HFQL QL, 1 env", f"HFQL QL, {VEC_ENVS} envs")


def epsilon_schedule(task: Task) -> Callable[[float], float]:
    """Epsilon by the remaining progress (1 -> 0): the schedule HFQL's exploration_* arguments build."""
    return LinearSchedule(task.eps_initial, task.eps_final, task.eps_fraction)


def reference_q_learning(task: Task, seed: int, steps: int) -> np.ndarray:
    """Plain tabular Q-learning: epsilon-greedy, one env, q[s, a] += alpha * (target - q[s, a])."""
    env = task.make()
    n_states, n_actions = int(env.observation_space.n), int(env.action_space.n)  # type: ignore[attr-defined]
    q = np.full((n_states, n_actions), task.q_init)
    rng = np.random.default_rng(seed)
    epsilon = epsilon_schedule(task)
    state, _ = env.reset(seed=seed)
    for t in range(steps):
        if rng.random() < epsilon(1.0 - t / steps):
            action = int(rng.integers(n_actions))
        else:
            action = int(np.argmax(q[state]))  # the first of tied maxima, as HFQL's greedy choice
        following, reward, terminated, truncated, _ = env.step(action)
        target = reward if terminated else reward + task.gamma * q[following].max()
        q[state, action] += task.alpha * (target - q[state, action])
        state = env.reset()[0] if terminated or truncated else following
    return q


def hfql_q_learning(task: Task, seed: int, steps: int, n_envs: int) -> HFQL:
    """HFQL on the same task and settings, through SB3's make_vec_env (variant QL: the table)."""
    env = make_vec_env(task.make, n_envs=n_envs, seed=seed)
    model = HFQL(
        env,
        variant="QL",
        learning_rate=task.alpha,
        gamma=task.gamma,
        q_init=task.q_init,
        exploration_initial_eps=task.eps_initial,
        exploration_final_eps=task.eps_final,
        exploration_fraction=task.eps_fraction,
        seed=seed,
    )
    return model.learn(steps)


def timed(train: Callable[[], Any]) -> tuple[Any, float, float]:
    wall, cpu = time.perf_counter(), time.process_time()
    result = train()
    return result, time.perf_counter() - wall, time.process_time() - cpu


def run_one(task: Task, learner: str, seed: int, steps: int, episodes: int) -> dict[str, Any]:
    if learner == "reference":
        q, wall, cpu = timed(lambda: reference_q_learning(task, seed, steps))
        score = evaluate(task, lambda s: int(np.argmax(q[s])), episodes)
    else:
        n_envs = 1 if learner.endswith(" 1 env") else VEC_ENVS
        model, wall, cpu = timed(lambda: hfql_q_learning(task, seed, steps, n_envs))
        score = evaluate(task, lambda s: int(model.predict(s, deterministic=True)[0]), episodes)
    return {"learner": learner, "seed": seed, "return": score, "wall_s": wall, "cpu_s": cpu}


def warm_up(tasks: dict[str, Task], steps: int = 800) -> None:
    """Compile (or load from numba's cache) every kernel HFQL uses here, before any timing."""
    for task in tasks.values():
        for n_envs in (1, VEC_ENVS):
            model = hfql_q_learning(task, 0, steps, n_envs)
            model.predict(task.make().reset(seed=0)[0], deterministic=True)


def summarise(runs: list[dict[str, Any]]) -> dict[str, Any]:
    returns = [r["return"] for r in runs]
    mean, half = interval95(returns)
    walls = [r["wall_s"] for r in runs]
    wall_half = interval95(walls)[1]
    return {  # a 95 % interval needs two seeds: 0 with one (--quick)
        "return_mean": mean,
        "return_ci95": half if np.isfinite(half) else 0.0,
        "return_worst": float(min(returns)),
        "wall_s_mean": float(np.mean(walls)),
        "wall_s_ci95": wall_half if np.isfinite(wall_half) else 0.0,
        "cpu_s_mean": float(np.mean([r["cpu_s"] for r in runs])),
    }


def report(results: dict[str, Any]) -> str:
    """The Markdown table of results/tabular.md."""
    lines = [
        "# Tabular Q-learning: HFQL's QL against a numpy reference",
        "",
        f"Command: `{results['command']}` ({results['machine']}). Seeds {list(results['seeds'])}; "
        f"return: mean of {results['eval_episodes']} greedy episodes on held-out env seeds, "
        f"then mean ± 95 % interval over the seeds, and the worst seed. Time: building the env(s) "
        f"and the learner and training (numba compilation excluded), mean over the seeds. "
        f"Ratio: HFQL's wall-clock / the reference's (below 1: HFQL is faster). "
        f"Reaches: HFQL's mean return >= the reference's mean minus its 95 % interval.",
        "",
        "| task | steps | learner | return | worst seed | wall-clock s | CPU s | ratio | reaches |",
        "|---|---:|---|---:|---:|---:|---:|---:|:---:|",
    ]
    for name, entry in results["tasks"].items():
        reference = entry["learners"]["reference"]
        for learner, row in entry["learners"].items():
            ratio = row["wall_s_mean"] / reference["wall_s_mean"]
            reaches = row["return_mean"] >= reference["return_mean"] - reference["return_ci95"]
            lines.append(
                f"| {name} | {entry['steps']:,} | {learner} | {row['return_mean']:.3f} ± "
                f"{row['return_ci95']:.3f} | {row['return_worst']:.3f} | {row['wall_s_mean']:.2f} ± "
                f"{row['wall_s_ci95']:.2f} | {row['cpu_s_mean']:.2f} | "
                f"{'' if learner == 'reference' else f'{ratio:.2f}'} | "
                f"{'' if learner == 'reference' else ('yes' if reaches else 'no')} |"
            )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--quick", action="store_true", help="tiny budgets, 1 seed, 3 episodes: a smoke test")
    parser.add_argument("--out", type=pathlib.Path, default=RESULTS, help="folder for tabular.md/.json")
    args = parser.parse_args(argv)
    seeds = SEEDS[:1] if args.quick else SEEDS
    episodes = 3 if args.quick else EVAL_EPISODES
    command = "python benchmarks/tabular.py" + (" --quick" if args.quick else "")
    warm_up(TASKS, 2 * VEC_ENVS if args.quick else 800)
    results: dict[str, Any] = {
        "command": command,
        "machine": f"{platform.machine()}, {platform.python_implementation()} {platform.python_version()}",
        "seeds": list(seeds),
        "eval_episodes": episodes,
        "tasks": {},
    }
    for name, task in TASKS.items():
        steps = 300 if args.quick else task.steps
        runs = [run_one(task, learner, seed, steps, episodes) for seed in seeds for learner in LEARNERS]
        results["tasks"][name] = {
            "steps": steps,
            "settings": asdict(task),
            "learners": {
                learner: {**summarise([r for r in runs if r["learner"] == learner])} for learner in LEARNERS
            },
            "runs": runs,
        }
        print(name, {k: round(v["return_mean"], 3) for k, v in results["tasks"][name]["learners"].items()})
    args.out.mkdir(parents=True, exist_ok=True)
    stem = "tabular_quick" if args.quick else "tabular"
    (args.out / f"{stem}.json").write_text(json.dumps(results, indent=1, allow_nan=False) + "\n")
    (args.out / f"{stem}.md").write_text(report(results))
    print(report(results))
    return results


if __name__ == "__main__":
    main()
