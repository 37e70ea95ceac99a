"""What the benchmark scripts share: tasks, one training run with held-out evaluations, the job
runner (processes or Ray), the 95 % interval, the report files and the learning-curve plot.

Scripts in this folder import it as ``import harness`` (Python puts a script's own folder first
on ``sys.path``); the tests find it through pytest's ``pythonpath``. Tuned HFQL settings are not
written here: they come from the package (``sb3_hfql/hyperparams/hfql.yml``).
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import shlex
import sys
import time
from collections.abc import Callable, Mapping
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import EvalCallback
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

from sb3_hfql.config import ZOO_RUN_KEYS

EVAL_SEED_BASE = 1000  # held-out env seeds: evaluation episode k resets with seed 1000 + k
ALGOS = ("hfql", "dqn", "sac")
LABELS = {"hfql": "HFQL", "dqn": "DQN", "sac": "SAC"}

# ---------------------------------------------------------------------------------------------
# RL Baselines3 Zoo's tuned hyperparameters (its hyperparams/dqn.yml and sac.yml)
# ---------------------------------------------------------------------------------------------


def zoo_hyperparameters(algo: str, env_id: str) -> tuple[dict[str, Any], int]:
    """RL Baselines3 Zoo's tuned settings for ``algo`` on ``env_id``, read from the installed zoo's own
    ``hyperparams/<algo>.yml``, as constructor arguments, and its training budget (n_timesteps)."""
    import ast
    from importlib.resources import files

    import yaml

    text = (files("rl_zoo3") / "hyperparams" / f"{algo}.yml").read_text(encoding="utf-8")
    section = dict(yaml.safe_load(text)[env_id])
    budget = int(float(section["n_timesteps"]))
    unsupported = [key for key in ("normalize", "env_wrapper", "frame_stack") if key in section]
    if unsupported or int(section.get("n_envs", 1)) != 1:
        raise ValueError(
            f"the zoo's {algo} settings for {env_id} use {unsupported or 'n_envs'}: not supported here"
        )
    params = {key: value for key, value in section.items() if key not in ZOO_RUN_KEYS}
    kwargs = params.get("policy_kwargs")
    if isinstance(kwargs, str):  # the zoo writes "dict(net_arch=[256, 256])": literals only here
        call = ast.parse(kwargs, mode="eval").body
        if not (isinstance(call, ast.Call) and isinstance(call.func, ast.Name) and call.func.id == "dict"):
            raise ValueError(f"cannot read the zoo's policy_kwargs {kwargs!r}")
        params["policy_kwargs"] = {kw.arg: ast.literal_eval(kw.value) for kw in call.keywords}
    for key, value in params.items():
        if isinstance(value, str) and value.startswith("lin_"):
            raise ValueError(
                f"the zoo's {algo} settings for {env_id} schedule {key} ({value}): not supported here"
            )
    return params, budget


class ZooSettings(Mapping):
    """RL Baselines3 Zoo's tuned settings of ``algo`` on ``env_id`` (with ``overrides`` on top), read
    from the installed zoo when first used, not when a script is imported."""

    def __init__(self, algo: str, env_id: str, **overrides: Any):
        self.algo, self.env_id, self.overrides = algo, env_id, overrides
        self._settings: dict[str, Any] | None = None

    def _resolved(self) -> dict[str, Any]:
        if self._settings is None:
            self._settings = {**zoo_hyperparameters(self.algo, self.env_id)[0], **self.overrides}
        return self._settings

    def __getitem__(self, key: str) -> Any:
        return self._resolved()[key]

    def __iter__(self):
        return iter(self._resolved())

    def __len__(self) -> int:
        return len(self._resolved())

    def __repr__(self) -> str:
        extra = "".join(f", {key}={value!r}" for key, value in self.overrides.items())
        return f"ZooSettings({self.algo!r}, {self.env_id!r}{extra})"


DQN_ZOO_MOUNTAIN_CAR = ZooSettings("dqn", "MountainCar-v0")
# For RobotNav and LaneKeeping, which the zoo does not tune: its LunarLander-v3 settings (the tuned
# entry closest in size), with learning after 1,000 steps and half a gradient step per env step.
DQN_ZOO_LUNAR_LANDER = ZooSettings("dqn", "LunarLander-v3", learning_starts=1000, gradient_steps=2)
# SAC: the zoo's tuned MountainCarContinuous-v0 settings (gSDE) for the mountain cars; SB3's
# defaults (with a 50k buffer) elsewhere.
SAC_ZOO_MOUNTAIN_CAR_CONTINUOUS = ZooSettings("sac", "MountainCarContinuous-v0")
SAC_DEFAULTS = dict(buffer_size=50_000, learning_starts=1000)


# ---------------------------------------------------------------------------------------------
# Tasks and environments
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Task:
    name: str
    env_id: str
    metric: str
    """what the threshold is on: "return" (mean episode return) or "success" (success rate)"""
    threshold: float
    threshold_note: str
    budgets: dict[str, int]
    """env steps per algorithm (a missing algorithm is not run on this task)"""
    hfql: dict[str, Any] | None
    """HFQL's settings; None: the tuned ones shipped for env_id (sb3_hfql/hyperparams/hfql.yml)"""
    dqn: dict[str, Any]
    sac: dict[str, Any]
    eval_every: int
    eval_episodes: int
    final_episodes: int
    eval_max_steps: int | None = None
    """step limit of the evaluation episodes (None: the registered one)"""
    dqn_bins: int = 3
    """DQN on a Box action: this many evenly spaced values per action dimension (the same
    candidates as HFQL's default action centres: low, middle, high)"""
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    reports_success: bool = True
    """the env sets info["is_success"] (Gymnasium's mountain cars do not)"""
    env_wrapper: str | None = None
    """a Gymnasium wrapper class by dotted path (the zoo's ``env_wrapper``), around every env of the task"""

    def settings(self, algo: str) -> dict[str, Any]:
        """The hyperparameters ``algo`` trains with on this task (a fresh copy)."""
        if algo == "hfql" and self.hfql is None:
            from sb3_hfql.hyperparams import tuned_hyperparameters

            return tuned_hyperparameters(self.env_id)
        # A deep copy: SB3 writes into policy_kwargs (SAC adds use_sde), and the table is shared.
        return copy.deepcopy(dict(getattr(self, algo)))


class DiscretisedAction(gym.ActionWrapper):
    """A Box action space as Discrete(bins ** dims): every combination of ``bins`` evenly spaced
    values per dimension (with 3 bins: low, middle, high, HFQL's default action centres)."""

    def __init__(self, env: gym.Env, bins: int = 3):
        super().__init__(env)
        space = env.action_space
        if not isinstance(space, gym.spaces.Box) or len(space.shape) != 1:
            raise ValueError(f"DiscretisedAction needs a 1-D Box action space, got {space}")
        axes = [np.linspace(lo, hi, bins) for lo, hi in zip(space.low, space.high, strict=True)]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, space.shape[0])
        self.table = grid.astype(space.dtype)
        self.action_space = gym.spaces.Discrete(len(self.table))

    def action(self, action):
        return self.table[int(action)]


def make_env(task: Task, algo: str, evaluation: bool = False) -> gym.Env:
    import sb3_hfql  # noqa: F401  (registers the sb3_hfql/ ids)

    kwargs = dict(task.env_kwargs)
    if evaluation and task.eval_max_steps is not None:
        kwargs["max_episode_steps"] = task.eval_max_steps
    env = gym.make(task.env_id, **kwargs)
    if task.env_wrapper is not None:
        import importlib

        module, _, name = task.env_wrapper.rpartition(".")
        env = getattr(importlib.import_module(module), name)(env)
    if algo == "dqn" and isinstance(env.action_space, gym.spaces.Box):
        env = DiscretisedAction(env, task.dqn_bins)
    return env


def evaluation_env(envs: list[gym.Env]) -> DummyVecEnv:
    """The envs as one VecEnv for SB3's ``evaluate_policy``, each in a ``Monitor`` (its episode returns)."""
    return DummyVecEnv([lambda env=env: Monitor(env) for env in envs])


def greedy_episodes(model, env: gym.Env, n: int, seed_base: int = EVAL_SEED_BASE) -> list[dict[str, Any]]:
    """``n`` greedy episodes of ``model`` on one env, episode k reset with seed ``seed_base + k`` (the
    episodes :func:`evaluate` plays): each episode's return, steps, whether it terminated (not by
    the time limit) and its last observation."""
    played = []
    for k in range(n):
        obs, _ = env.reset(seed=seed_base + k)
        total, steps, terminated, truncated = 0.0, 0, False, False
        while not (terminated or truncated):
            action, _ = model.predict(obs, deterministic=True)
            obs, reward, terminated, truncated, _ = env.step(action)
            total += float(reward)
            steps += 1
        played.append(dict(ret=total, steps=steps, terminated=bool(terminated), last=np.asarray(obs)))
    return played


def evaluate(model, envs: list[gym.Env], seed_base: int = EVAL_SEED_BASE) -> tuple[float, float, list]:
    """SB3's ``evaluate_policy``, greedy, one episode on each env, env k reset with seed
    ``seed_base + k`` (held-out seeds). Returns (mean return, success rate, returns)."""
    vec_env = evaluation_env(envs)
    vec_env.seed(seed_base)
    successes: list[bool] = []

    def record_success(locals_: dict[str, Any], _globals: dict[str, Any]) -> None:
        if locals_["done"]:
            successes.append(bool(locals_["info"].get("is_success", False)))

    returns, _ = evaluate_policy(
        model,
        vec_env,
        n_eval_episodes=len(envs),
        deterministic=True,
        return_episode_rewards=True,
        callback=record_success,
    )
    return float(np.mean(returns)), float(np.mean(successes)), [float(r) for r in returns]


# ---------------------------------------------------------------------------------------------
# One run
# ---------------------------------------------------------------------------------------------
class PeriodicEvaluation(EvalCallback):
    """SB3's ``EvalCallback`` on held-out env seeds (the same episodes at every evaluation), every
    ``every`` env steps, with the training time that excludes the evaluations.

    ``curve`` collects one point per evaluation: steps, training seconds, mean return, success rate.
    """

    def __init__(
        self,
        eval_envs: list[gym.Env],
        every: int,
        clock: Callable[[], float] = time.perf_counter,
        seed_base: int = EVAL_SEED_BASE,
    ):
        super().__init__(
            evaluation_env(eval_envs), n_eval_episodes=len(eval_envs), eval_freq=every, warn=False
        )
        self.every, self.clock, self.seed_base = every, clock, seed_base
        self.curve: list[dict[str, float]] = []

    def _on_training_start(self) -> None:
        self.started = self.clock()
        self.eval_seconds = 0.0

    def training_seconds(self) -> float:
        return self.clock() - self.started - self.eval_seconds

    def _on_step(self) -> bool:
        if self.n_calls % self.eval_freq != 0:
            return True
        seconds = self.training_seconds()
        tick = self.clock()
        assert self.eval_env is not None
        self.eval_env.seed(self.seed_base)  # the same held-out episodes each time
        keep_going = super()._on_step()
        self.eval_seconds += self.clock() - tick
        success = float(np.mean(self._is_success_buffer)) if self._is_success_buffer else 0.0
        self.curve.append(
            dict(steps=self.num_timesteps, seconds=seconds, ret=float(self.last_mean_reward), success=success)
        )
        return keep_going


def build_model(task: Task, algo: str, seed: int, hyperparams: dict[str, Any] | None = None):
    """The model of ``algo`` on ``task`` (hyperparams: this table's, or the ones given)."""
    env = make_env(task, algo)
    params = task.settings(algo) if hyperparams is None else copy.deepcopy(hyperparams)
    if algo == "hfql":
        from sb3_hfql import HFQL

        return HFQL("FuzzyPolicy", env, seed=seed, **params)
    if algo == "dqn":
        from stable_baselines3 import DQN

        return DQN("MlpPolicy", env, seed=seed, device="cpu", **params)
    if algo == "sac":
        from stable_baselines3 import SAC

        return SAC("MlpPolicy", env, seed=seed, device="cpu", **params)
    raise ValueError(f"unknown algorithm {algo!r}; expected one of {ALGOS}")


def parameter_count(model, algo: str) -> int:
    """Learned numbers: HFQL's q-values of its rules, or the sizes of the trained networks."""
    if algo == "hfql":
        return int(model.n_rules * model.policy.n_actions)
    if algo == "dqn":
        return int(sum(p.numel() for p in model.q_net.parameters()))
    networks = [model.actor, model.critic]  # SAC; critic_target is a copy
    extra = 1 if getattr(model, "log_ent_coef", None) is not None else 0
    return int(sum(p.numel() for net in networks for p in net.parameters()) + extra)


def evaluation_interval(task: Task, budget: int) -> int:
    """Env steps between two periodic evaluations: at least five however small the budget (SAC's)."""
    return min(task.eval_every, max(budget // 5, 1))


def run(
    task: Task,
    algo: str,
    seed: int,
    hyperparams: dict[str, Any] | None = None,
    budget: int | None = None,
    clock: Callable[[], float] = time.perf_counter,
    eval_seed_base: int = EVAL_SEED_BASE,
) -> dict[str, Any]:
    """Train one seed with periodic held-out evaluations (episode k on env seed ``eval_seed_base + k``;
    the reporting runs use 1000+, tuning 500+); returns its raw numbers."""
    import torch

    torch.set_num_threads(1)
    model = build_model(task, algo, seed, hyperparams)
    budget = int(budget or task.budgets[algo])
    eval_envs = [make_env(task, algo, evaluation=True) for _ in range(task.eval_episodes)]
    every = evaluation_interval(task, budget)

    callback = PeriodicEvaluation(eval_envs, every, clock, eval_seed_base)
    model.learn(budget, callback=callback)
    curve = callback.curve
    train_seconds = callback.training_seconds()
    final_envs = [make_env(task, algo, evaluation=True) for _ in range(task.final_episodes)]
    final_return, final_success, final_returns = evaluate(model, final_envs, eval_seed_base)
    if not curve or curve[-1]["steps"] < model.num_timesteps:  # the final evaluation ends the curve
        curve.append(
            dict(steps=model.num_timesteps, seconds=train_seconds, ret=final_return, success=final_success)
        )
    for env in eval_envs + final_envs:
        env.close()
    model.env.close()
    key = "ret" if task.metric == "return" else "success"
    reached = next((point for point in curve if point[key] >= task.threshold), None)
    return dict(
        task=task.name,
        algo=algo,
        seed=seed,
        budget=budget,
        curve=curve,
        final_return=final_return,
        final_success=final_success,
        final_returns=final_returns,
        final_metric=final_return if task.metric == "return" else final_success,
        steps_to_threshold=None if reached is None else int(reached["steps"]),
        seconds_to_threshold=None if reached is None else float(reached["seconds"]),
        train_seconds=train_seconds,
        steps_per_second=budget / max(train_seconds, 1e-9),
        parameters=parameter_count(model, algo),
        n_rules=int(model.n_rules) if algo == "hfql" else None,
    )


# ---------------------------------------------------------------------------------------------
# Many runs, statistics, reports
# ---------------------------------------------------------------------------------------------
def _worker_init() -> None:
    import torch

    torch.set_num_threads(1)


def run_jobs(
    job_fn: Callable[[Any], dict],
    jobs: list,
    workers: int,
    backend: str = "process",
    ray_address: str | None = None,
    describe: Callable[[dict], str] | None = None,
) -> list[dict]:
    """``job_fn(job)`` for every job, on worker processes (``workers``; 1: in this process) or a Ray
    cluster; results in completion order, one progress line per result on stderr (``describe``)."""
    results: list[dict] = []

    def report(result: dict) -> None:
        results.append(result)
        text = describe(result) if describe is not None else describe_run(result)
        print(f"[{len(results)}/{len(jobs)}] {text}", file=sys.stderr, flush=True)

    if backend == "ray":
        try:
            import ray
        except ImportError as error:
            raise SystemExit(
                "--backend ray needs Ray, which is not installed: pip install 'sb3-hfql[ray]' "
                "(or pip install 'ray[default]'), or use --backend process"
            ) from error
        ray.init(address=ray_address, ignore_reinit_error=True, log_to_driver=False)
        remote = ray.remote(num_cpus=1)(job_fn)
        pending = [remote.remote(job) for job in jobs]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            report(ray.get(done[0]))
        return results
    if backend != "process":
        raise SystemExit(f"--backend must be 'process' or 'ray', got {backend!r}")
    if workers == 1:  # in this process: no spawn, and the same timings as a worker's
        _worker_init()
        for job in jobs:
            report(job_fn(job))
        return results
    import multiprocessing

    context = multiprocessing.get_context("spawn")  # torch and numba are not fork-safe
    with ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=_worker_init) as pool:
        futures = [pool.submit(job_fn, job) for job in jobs]
        for future in as_completed(futures):
            report(future.result())
    return results


REPOSITORY = Path(__file__).resolve().parent.parent


def chosen_names(parser: argparse.ArgumentParser, text: str, known: Any, what: str) -> list[str]:
    """The comma-separated names of ``text`` (blanks dropped), each one of ``known``; otherwise
    ``parser.error`` (exit 2) names the unknown ones and the choices: ``"unknown task(s) ['Nope'];
    choose from ['RobotNav', 'LaneKeeping']"``."""
    names = [name.strip() for name in text.split(",") if name.strip()]
    unknown = [name for name in names if name not in known]
    if unknown:
        parser.error(f"unknown {what}(s) {unknown}; choose from {list(known)}")
    return names


def command_line(script: str, argv: list[str]) -> str:
    """The command that made a results file, as anyone can rerun it from the repository root:
    paths inside the repository relative to it, and an absolute path outside it (a scratch
    ``--out-dir``) shown as its last folder's name; a word the shell would split is quoted."""
    words = []
    for word in argv:
        if word.startswith("/"):
            path = Path(word)
            word = str(path.relative_to(REPOSITORY)) if path.is_relative_to(REPOSITORY) else path.name
        words.append(shlex.quote(word))
    return " ".join(["python", f"benchmarks/{script}", *words])


COMMAND_PREFIX = "Command: `"  # how a report's first lines name the command that made it


def recorded_command(report: Path) -> str:
    """The command a report of :func:`command_line` names, ready for the shell. Reports written
    before command_line quoted its words hold a value of several words unquoted (``--candidates cp
    section;cp 2 splits``): the words up to the next flag are that flag's one value. A ValueError
    when the report names no command."""
    for line in report.read_text().splitlines():
        if line.startswith(COMMAND_PREFIX):
            words = shlex.split(line[len(COMMAND_PREFIX) :].partition("`")[0])
            break
    else:
        raise ValueError(f"{report} names no command (no line starting {COMMAND_PREFIX!r})")
    grouped: list[str] = []
    for word in words[2:]:  # past "python benchmarks/<script>"
        if grouped and not word.startswith("--") and not grouped[-1].startswith("--"):
            grouped[-1] += " " + word  # a value's next word
        else:
            grouped.append(word)  # a flag, or the first word of its value
    return " ".join([*words[:2], *(shlex.quote(word) for word in grouped)])


def arguments_record(args: Any) -> dict[str, str]:
    """A script's parsed arguments as text for its results file, paths shown as ``command_line`` does."""
    record = {}
    for key, value in vars(args).items():
        text = str(value)
        if isinstance(value, Path) and value.is_absolute():
            text = str(value.relative_to(REPOSITORY)) if value.is_relative_to(REPOSITORY) else value.name
        record[key] = text
    return record


def interval95(values: list[float] | np.ndarray) -> tuple[float, float]:
    """Mean and half-width of the 95 % t-interval of the mean (NaN half-width below two values)."""
    from scipy import stats

    array = np.asarray(values, dtype=np.float64)
    array = array[np.isfinite(array)]
    if len(array) == 0:
        return float("nan"), float("nan")
    if len(array) < 2:
        return float(array.mean()), float("nan")
    half = stats.t.ppf(0.975, len(array) - 1) * array.std(ddof=1) / math.sqrt(len(array))
    return float(array.mean()), float(half)


def seed_summary(rows: list[dict]) -> dict[str, Any]:
    """The final returns of one cell's runs (one per training seed): mean, 95 % half-width, worst
    seed, the returns in seed order, and the mean training seconds per run."""
    finals = [r["final_return"] for r in sorted(rows, key=lambda r: r["seed"])]
    mean, half = interval95(finals)
    return dict(
        mean=mean,
        half=half,
        worst=min(finals),
        per_seed=finals,
        seconds=float(np.mean([r["train_seconds"] for r in rows])),
    )


def median_or_none(values: list[float | None]) -> float | None:
    """Median with unreached (None) counted as infinite: None if half or more did not reach."""
    finite = sorted(math.inf if v is None else float(v) for v in values)
    n = len(finite)
    middle = finite[n // 2] if n % 2 else 0.5 * (finite[n // 2 - 1] + finite[n // 2])
    return None if math.isinf(middle) else float(middle)


def write_report(
    output_dir: Path, stem: str, lines: list[str], args: argparse.Namespace | Any, rows: Any
) -> None:
    """``<stem>.md`` from lines and ``<stem>.json`` holding the arguments and the rows."""
    output_dir = Path(output_dir)
    output_dir.mkdir(parents=True, exist_ok=True)
    (output_dir / f"{stem}.md").write_text("\n".join(lines).rstrip() + "\n")
    raw = {"args": arguments_record(args), "rows": rows}
    (output_dir / f"{stem}.json").write_text(json.dumps(raw, indent=1, default=repr))


def describe_run(result: dict) -> str:
    """One line of a run() result: task, algorithm, seed, final metric, threshold, seconds."""
    return (
        f"{result['task']:>21} {result['algo']:>4} seed {result['seed']}: final {result['final_metric']:.3f}, "
        f"threshold at {result['steps_to_threshold']} steps, {result['train_seconds']:.1f} s"
    )


def plot_curves(
    path: str, task: Task, results: list[dict], algos: tuple[str, ...] = ALGOS, key: str = "algo"
) -> None:
    """Learning curves on ``task`` of each group of runs (``result[key]`` in ``algos``): against env
    steps and against training wall-clock."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    metric, label = ("ret", "mean return") if task.metric == "return" else ("success", "success rate")
    figure, axes = plt.subplots(1, 2, figsize=(11, 4))
    colours = {"hfql": "tab:blue", "dqn": "tab:orange", "sac": "tab:green"}
    colours.update({"default": "tab:cyan", "tuned": "tab:blue", "baseline": "tab:orange"})
    for algo in algos:
        runs = [r for r in results if r["task"] == task.name and r[key] == algo and r["curve"]]
        if not runs:
            continue
        length = min(len(r["curve"]) for r in runs)
        steps = np.array([p["steps"] for p in runs[0]["curve"][:length]])
        values = np.array([[p[metric] for p in r["curve"][:length]] for r in runs])
        seconds = np.array([[p["seconds"] for p in r["curve"][:length]] for r in runs]).mean(axis=0)
        mean = values.mean(axis=0)
        half = np.array([interval95(list(column))[1] for column in values.T]) if len(runs) > 1 else 0 * mean
        # A t-interval can leave the observed range (success above 1): clip it to the seeds' span.
        low, high = np.maximum(mean - half, values.min(axis=0)), np.minimum(mean + half, values.max(axis=0))
        name = f"{LABELS.get(algo, algo)} ({len(runs)} seeds)"
        for axis, x in ((axes[0], steps), (axes[1], seconds)):
            axis.plot(x, mean, color=colours.get(algo), label=name)
            axis.fill_between(x, low, high, color=colours.get(algo), alpha=0.2)
    for axis in axes:
        axis.axhline(task.threshold, color="grey", linestyle="--", linewidth=1, label="threshold")
        axis.set_ylabel(f"{label} (held-out seeds)")
        axis.grid(alpha=0.3)
    axes[0].set_xlabel("env steps")
    axes[1].set_xlabel("training wall-clock [s] (log)")
    axes[1].set_xscale("log")
    axes[0].legend(loc="best", fontsize=8)
    figure.suptitle(
        f"{task.name} ({task.env_id}): mean over seeds, 95 % t-interval clipped to the seeds' range"
    )
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)
