"""HFQL's quality bars on SB3's classic tasks: solve rates, a learning curve against DQN, and speed.

Run:
    .venv/bin/python benchmarks/sb3_quality.py           # the full measurement (writes benchmarks/results/)
    .venv/bin/python benchmarks/sb3_quality.py --quick   # a smoke of the same pipeline, in seconds

1. MountainCarContinuous-v0, HFQL with default hyperparameters, seeds 0-9, 50,000 steps each:
   deterministic evaluation over 10 episodes; the bar is a mean >= 90 for at least 9 of 10 seeds.
2. MountainCar-v0 (Discrete actions), seeds 0-9, 100,000 steps, HFQL with the settings of
   sb3_hfql/hyperparams/hfql.yml (FQL(lambda)): the bar is >= -120 for at least 8 of 10 seeds; plus the
   learning curve (deterministic evaluation every --curve-every steps) against SB3's DQN with the
   RL Zoo's tuned settings for MountainCar-v0, over --dqn-seeds seeds and 120,000 steps.
3. Speed, in one run: env steps per second of HFQL.learn on MountainCarContinuous-v0 against
   stepping the same DummyVecEnv + Monitor with a fixed action (the bar: >= 50 %), with DQN's
   steps per second (zoo settings, MountainCar-v0) beside them. Numba compiles before timing.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path
from typing import Any

import numpy as np
from harness import DQN_ZOO_MOUNTAIN_CAR, run_jobs

from sb3_hfql.hyperparams import tuned_hyperparameters

parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
parser.add_argument("--quick", action="store_true")
parser.add_argument("--seeds", type=int, default=10)
parser.add_argument("--mcc-steps", type=int, default=50_000)
parser.add_argument("--mc-steps", type=int, default=100_000)
parser.add_argument("--dqn-steps", type=int, default=120_000)
parser.add_argument("--dqn-seeds", type=int, default=3)
parser.add_argument("--curve-every", type=int, default=10_000)
parser.add_argument("--eval-episodes", type=int, default=10)
parser.add_argument("--speed-steps", type=int, default=30_000)
parser.add_argument("--workers", type=int, default=2)
parser.add_argument("--output-dir", type=Path, default=Path(__file__).parent / "results")

# The speed table's second HFQL row: MountainCarContinuous-v0 with the two-input defaults before 0.3.
OLD_TWO_INPUT_DEFAULTS: dict[str, Any] = dict(grid=7, trace_lambda=0.0)

# MountainCar-v0: the tuned settings shipped in the package (its grid names the plotted curve).
MC_GRID = tuned_hyperparameters("MountainCar-v0")["grid"]


def _one_thread() -> None:
    """One torch thread per worker: the workers already use every core."""
    import torch

    torch.set_num_threads(1)


def _evaluate(model, env_id: str, episodes: int, seed: int) -> float:
    import gymnasium as gym
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor

    env = Monitor(gym.make(env_id))
    env.reset(seed=seed)
    mean, _ = evaluate_policy(model, env, n_eval_episodes=episodes, deterministic=True)
    return float(mean)


def _curve_callback(env_id: str, every: int, episodes: int, seed: int, points: list):
    from stable_baselines3.common.callbacks import BaseCallback

    class Curve(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps % every < self.training_env.num_envs:
                points.append((self.num_timesteps, _evaluate(self.model, env_id, episodes, seed + 10_000)))
            return True

    return Curve()


def train_hfql(env_id: str, seed: int, steps: int, kwargs: dict, curve_every: int, episodes: int) -> dict:
    from sb3_hfql import HFQL

    _one_thread()
    points: list = []
    tic = time.perf_counter()
    model = HFQL(env_id, seed=seed, **kwargs)
    callback = _curve_callback(env_id, curve_every, 5, seed, points) if curve_every else None
    model.learn(steps, callback=callback)
    seconds = time.perf_counter() - tic
    return {
        "seed": seed,
        "eval": _evaluate(model, env_id, episodes, seed + 1000),
        "seconds": seconds,
        "curve": points,
        "rules": model.n_rules,
    }


def train_dqn(seed: int, steps: int, curve_every: int) -> dict:
    from stable_baselines3 import DQN

    _one_thread()
    points: list = []
    tic = time.perf_counter()
    model = DQN("MlpPolicy", "MountainCar-v0", seed=seed, device="cpu", **DQN_ZOO_MOUNTAIN_CAR)
    model.learn(steps, callback=_curve_callback("MountainCar-v0", curve_every, 5, seed, points))
    seconds = time.perf_counter() - tic
    return {
        "seed": seed,
        "eval": _evaluate(model, "MountainCar-v0", 10, seed + 1000),
        "seconds": seconds,
        "curve": points,
    }


def measure_speed(steps: int, repeats: int = 3) -> dict:
    """Steps per second of three loops in this one process, after a warm-up of each."""
    import gymnasium as gym
    from stable_baselines3 import DQN
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    from sb3_hfql import HFQL

    _one_thread()
    episodes: dict[str, int] = {}  # episodes ended in the timed steps of each env loop (the last repeat)

    def fixed_action_rate(n: int) -> float:
        env = DummyVecEnv([lambda: Monitor(gym.make("MountainCarContinuous-v0"))])
        env.reset()
        action = np.array([[0.5]], dtype=np.float32)
        ends = 0
        tic = time.perf_counter()
        for _ in range(n):
            ends += int(env.step(action)[2][0])
        episodes["fixed"] = ends
        return n / (time.perf_counter() - tic)

    def replayed_action_rate(n: int) -> float:
        """The same env loop stepping the actions HFQL.learn took (so its episodes, and their resets)."""
        from stable_baselines3.common.callbacks import BaseCallback

        class Record(BaseCallback):
            def _on_step(self) -> bool:
                taken.append(np.array(self.locals["actions"], dtype=np.float32))
                ended.append(bool(self.locals["dones"][0]))
                return True

        taken: list[np.ndarray] = []
        ended: list[bool] = []
        model = HFQL("MountainCarContinuous-v0", seed=0)
        model.learn(2_000, callback=Record())
        model.learn(n, reset_num_timesteps=False, callback=Record())
        env = DummyVecEnv([lambda: Monitor(gym.make("MountainCarContinuous-v0"))])
        env.seed(0)  # as HFQL(..., seed=0) seeds its env: the replay retraces its episodes
        env.reset()
        for action in taken[:-n]:
            env.step(action)
        ends = 0
        tic = time.perf_counter()
        for action in taken[-n:]:
            ends += int(env.step(action)[2][0])
        episodes["replayed"] = ends
        episodes["hfql"] = sum(ended[-n:])  # the replay's must match: it retraced HFQL's episodes
        return n / (time.perf_counter() - tic)

    def hfql_rate(n: int, **settings: Any) -> float:
        model = HFQL("MountainCarContinuous-v0", seed=0, **settings)
        model.learn(2_000)  # compile (or load the cache) outside the timing
        tic = time.perf_counter()
        model.learn(n, reset_num_timesteps=False)
        return n / (time.perf_counter() - tic)

    def dqn_rate(n: int) -> float:
        model = DQN("MlpPolicy", "MountainCar-v0", seed=0, device="cpu", **DQN_ZOO_MOUNTAIN_CAR)
        model.learn(2_000)
        tic = time.perf_counter()
        model.learn(n, reset_num_timesteps=False)
        return n / (time.perf_counter() - tic)

    fixed, replayed, hfql, old, dqn = [], [], [], [], []
    for _ in range(repeats):  # interleaved repeats: the machine is shared, medians are steadier
        fixed.append(fixed_action_rate(steps))
        replayed.append(replayed_action_rate(steps))
        hfql.append(hfql_rate(steps))
        old.append(hfql_rate(steps, **OLD_TWO_INPUT_DEFAULTS))
        dqn.append(dqn_rate(max(steps // 5, 2_000)))
    return {
        "fixed_action_steps_per_s": float(np.median(fixed)),
        "hfql_steps_per_s": float(np.median(hfql)),
        "hfql_02_defaults_steps_per_s": float(np.median(old)),
        "dqn_steps_per_s": float(np.median(dqn)),
        "hfql_over_fixed": float(np.median(hfql) / np.median(fixed)),
        "replayed_action_steps_per_s": float(np.median(replayed)),
        "hfql_over_replayed": float(np.median(hfql) / np.median(replayed)),
        "fixed_action_episodes": episodes["fixed"],
        "replayed_action_episodes": episodes["replayed"],
        "hfql_episodes": episodes["hfql"],
    }


def run_job(job: tuple) -> dict:
    """One training run of the report (the harness's run_jobs runs them on spawned workers)."""
    kind, seed, args = job
    if kind == "mountaincar_continuous":
        result = train_hfql("MountainCarContinuous-v0", seed, args.mcc_steps, {}, 0, args.eval_episodes)
    elif kind == "mountaincar":
        result = train_hfql(
            "MountainCar-v0",
            seed,
            args.mc_steps,
            tuned_hyperparameters("MountainCar-v0"),
            args.curve_every,
            args.eval_episodes,
        )
    else:
        result = train_dqn(seed, args.dqn_steps, args.curve_every)
    return {"kind": kind, **result}


def main() -> None:
    args = parser.parse_args()
    if args.quick:
        args.seeds, args.mcc_steps, args.mc_steps, args.dqn_steps, args.dqn_seeds = 2, 3_000, 3_000, 3_000, 1
        args.curve_every, args.eval_episodes, args.speed_steps = 1_500, 2, 2_000
    out = args.output_dir
    out.mkdir(parents=True, exist_ok=True)
    suffix = "_quick" if args.quick else ""
    wall = time.perf_counter()
    seeds = list(range(args.seeds))
    jobs = [("mountaincar_continuous", s, args) for s in seeds]
    jobs += [("mountaincar", s, args) for s in seeds]
    jobs += [("dqn_mountaincar", s, args) for s in range(args.dqn_seeds)]
    results = run_jobs(
        run_job, jobs, args.workers, describe=lambda r: f"{r['kind']} seed {r['seed']}: {r['eval']:.1f}"
    )
    by_kind = {
        kind: sorted((r for r in results if r["kind"] == kind), key=lambda r: r["seed"])
        for kind, _, _ in jobs
    }
    mcc, mc, dqn = by_kind["mountaincar_continuous"], by_kind["mountaincar"], by_kind["dqn_mountaincar"]
    speed = measure_speed(args.speed_steps, repeats=1 if args.quick else 3)
    wall = time.perf_counter() - wall

    mcc_solved = sum(r["eval"] >= 90 for r in mcc)
    mc_solved = sum(r["eval"] >= -120 for r in mc)
    report = {
        "mountaincar_continuous": mcc,
        "mountaincar": mc,
        "dqn_mountaincar": dqn,
        "speed": speed,
        "wall_seconds": wall,
        "cpu_count": os.cpu_count(),
    }
    (out / f"sb3_quality{suffix}.json").write_text(json.dumps(report, indent=1))
    plot_curves(mc, dqn, out / f"mountaincar_vs_dqn{suffix}.png")

    command = "python benchmarks/sb3_quality.py" + (" --quick" if args.quick else "")
    lines = [
        "# HFQL on SB3's classic tasks",
        "",
        f"Command: `{command}`; {os.cpu_count()} CPU cores shared, wall-clock {wall:.0f} s.",
        "",
        f"## MountainCarContinuous-v0, default HFQL, {args.mcc_steps:,} steps",
        "",
        f"Solved (deterministic mean over {args.eval_episodes} episodes >= 90): **{mcc_solved} of {len(mcc)} seeds** "
        f"(bar: 9 of 10). Per seed: " + ", ".join(f"{r['seed']}: {r['eval']:.1f}" for r in mcc) + ".",
        f"Mean {np.mean([r['eval'] for r in mcc]):.1f}; training {np.mean([r['seconds'] for r in mcc]):.1f} s per seed.",
        "",
        f"## MountainCar-v0, HFQL {tuned_hyperparameters('MountainCar-v0')}, {args.mc_steps:,} steps",
        "",
        f">= -120: **{mc_solved} of {len(mc)} seeds** (bar: 8 of 10). Per seed: "
        + ", ".join(f"{r['seed']}: {r['eval']:.1f}" for r in mc)
        + ".",
        f"Mean {np.mean([r['eval'] for r in mc]):.1f}; training {np.mean([r['seconds'] for r in mc]):.1f} s per seed "
        "(including the curve's evaluations).",
        "",
        f"DQN (RL Zoo settings), {args.dqn_steps:,} steps, {len(dqn)} seeds: final "
        + ", ".join(f"{r['eval']:.1f}" for r in dqn)
        + f"; {np.mean([r['seconds'] for r in dqn]):.0f} s per seed. The zoo reports -100.8 +- 9.9 at 120k steps.",
        "",
        f"![learning curves](mountaincar_vs_dqn{suffix}.png)",
        "",
        "## Speed (one process, medians of 3 interleaved repeats)",
        "",
        "| loop | env steps / s |",
        "|---|---|",
        f"| DummyVecEnv + Monitor, MountainCarContinuous-v0, fixed action | {speed['fixed_action_steps_per_s']:,.0f} |",
        "| DummyVecEnv + Monitor, MountainCarContinuous-v0, replaying HFQL.learn's actions (its episodes "
        f"and resets) | {speed['replayed_action_steps_per_s']:,.0f} |",
        f"| HFQL.learn, MountainCarContinuous-v0 | {speed['hfql_steps_per_s']:,.0f} |",
        f"| HFQL.learn, MountainCarContinuous-v0, 0.2's defaults (7 x 7, no traces) | "
        f"{speed.get('hfql_02_defaults_steps_per_s', float('nan')):,.0f} |",
        f"| DQN.learn (zoo settings), MountainCar-v0 | {speed['dqn_steps_per_s']:,.0f} |",
        "",
        f"HFQL.learn runs at **{100 * speed['hfql_over_fixed']:.0f} %** of the bare env loop (bar: >= 50 %), "
        f"{speed['hfql_steps_per_s'] / speed['dqn_steps_per_s']:.0f}x DQN's steps per second; at "
        f"{100 * speed['hfql_over_replayed']:.0f} % of the same loop replaying its own actions, whose episodes "
        f"end (and reset) where HFQL's do: {speed['replayed_action_episodes']:,} episodes in the "
        f"{args.speed_steps:,} timed steps, against {speed['fixed_action_episodes']:,} with the fixed action.",
    ]
    (out / f"sb3_quality{suffix}.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


def plot_curves(mc: list, dqn: list, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for runs, label, colour in [
        (mc, f"HFQL (FQL(lambda), {MC_GRID}x{MC_GRID} grid)", "tab:blue"),
        (dqn, "DQN (RL Zoo settings)", "tab:orange"),
    ]:
        curves = [np.array(r["curve"]) for r in runs if len(r["curve"])]
        if not curves:
            continue
        length = min(len(c) for c in curves)
        steps = curves[0][:length, 0]
        values = np.stack([c[:length, 1] for c in curves])
        mean = values.mean(axis=0)
        ax.plot(steps, mean, label=f"{label}, {len(curves)} seeds", color=colour)
        if len(curves) > 1:
            ax.fill_between(steps, values.min(axis=0), values.max(axis=0), alpha=0.2, color=colour)
    ax.axhline(-110, color="grey", linestyle="--", label="solved (-110)")
    ax.set(xlabel="env steps", ylabel="deterministic return (5 episodes)", title="MountainCar-v0")
    ax.legend(loc="lower right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
