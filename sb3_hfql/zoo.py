"""HFQL inside RL Baselines3 Zoo: training, tuning with Optuna, and replaying, as for SB3's algorithms.

The zoo picks algorithms from ``rl_zoo3.utils.ALGOS`` and Optuna samplers from
``rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER``. :func:`register` adds ``"hfql"`` to both (and
to the table that turns a stored trial back into hyperparameters); the entry points then run
the zoo's own ``train()`` and ``enjoy()``, with ``--algo hfql`` and, unless ``--conf-file`` is
given, the hyperparameters shipped in the package (``sb3_hfql/hyperparams/hfql.yml``). Every
other flag is the zoo's (``sb3-hfql-zoo --help``)::

    sb3-hfql-zoo --env MountainCar-v0 -n 100000 --seed 0 -f logs/            # train
    sb3-hfql-zoo --env CartPole-v1 -optimize --n-trials 50 --n-jobs 2 -f logs/ # tune with Optuna
    sb3-hfql-zoo --env Acrobot-v1 -optimize --storage sqlite:///hfql.db --study-name acrobot
    sb3-hfql-zoo-enjoy --env MountainCar-v0 -f logs/ --no-render -n 1000       # replay the model
    sb3-hfql-zoo-record-video --env MountainCar-v0 -f logs/ -n 1000 -o videos/ # record a video

``-optimize`` samples HFQL's learning settings and rule base with :func:`sample_hfql_params`
and scores each trial with :func:`experiment_manager_class`'s objective: the **median** over
``--trial-seeds`` (default 3) training seeds 0, 1, ... of the mean return on ``--eval-episodes``
(default 20 here, more than 10 required) greedy episodes on held-out env seeds 500, 501, ...
(the reporting runs of the benchmarks train on seeds 100+ and evaluate on env seeds 1000+).
The zoo's own objective trains one unseeded model and scores its last 5-episode evaluation,
which picks lucky trials. ``--storage`` shares one study between machines as for any zoo algorithm. The model is written
where the zoo writes it: ``<log-folder>/hfql/<env>_<run>/<env>.zip`` (a "/" in the env id becomes
"-"); load it with ``HFQL.load``. Requires ``pip install "sb3-hfql[zoo]"``.
"""

from __future__ import annotations

import os
import statistics
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from sb3_hfql.hyperparams import HYPERPARAMS_FILE

ALGO = "hfql"

# The rule-base budgets the sampler chooses from when it grows a rule base.
SAMPLED_BUDGETS = (100, 300, 1000, 3000)
# Which kinds of rule base the sampler tries: "uniform,grown" (the default) or one of them. The zoo
# builds each trial's model outside the guard that prunes failed trials, so a uniform grid that the
# memory cap refuses (12 sets on each of 8 inputs: 12^8 rules) ends the study; on many inputs,
# set SB3_HFQL_ZOO_RULE_BASES=grown.
RULE_BASES_VARIABLE = "SB3_HFQL_ZOO_RULE_BASES"
RULE_BASE_KINDS = ("uniform", "grown")


# The tuning objective (-optimize with --algo hfql): the median over this many training seeds.
TRIAL_SEEDS_FLAG = "--trial-seeds"
DEFAULT_TRIAL_SEEDS = 3
MIN_TRIAL_SEEDS = 3
# Training seeds 0 .. n-1: the tuning seeds, below the reporting seeds (100+) of the benchmarks.
MAX_TRIAL_SEEDS = 100
# Episodes per evaluation when -optimize is given without --eval-episodes; fewer than 11 are refused.
DEFAULT_EVAL_EPISODES = 20
MIN_EVAL_EPISODES = 11
# Evaluation episode k of every trial and seed resets with env seed 500 + k: held out from the
# training envs (seeded 0 .. n-1) and from the reporting evaluations (env seeds 1000+).
TUNING_EVAL_SEED_BASE = 500
MAX_EVAL_EPISODES = 500


def sampled_rule_bases() -> list[str]:
    """The rule-base kinds ``sample_hfql_params`` chooses from (``SB3_HFQL_ZOO_RULE_BASES``)."""
    text = os.environ.get(RULE_BASES_VARIABLE, ",".join(RULE_BASE_KINDS))
    kinds = [kind.strip() for kind in text.split(",") if kind.strip()]
    if not kinds or any(kind not in RULE_BASE_KINDS for kind in kinds):
        raise ValueError(
            f"{RULE_BASES_VARIABLE} must name some of {list(RULE_BASE_KINDS)}, comma-separated; got {text!r}"
        )
    return kinds


def default_config() -> Path:
    """The packaged hyperparameter file (RL Zoo format), used unless ``--conf-file`` is given."""
    return HYPERPARAMS_FILE


def sample_hfql_params(trial: Any, n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """Optuna's suggestions for HFQL (the zoo's sampler signature): learning rate, discount, traces,
    optimism, exploration, and a uniform or a grown rule base. Returns HFQL constructor arguments."""
    params: dict[str, Any] = {
        "learning_rate": trial.suggest_float("learning_rate", 0.01, 0.5, log=True),
        "one_minus_gamma": trial.suggest_float("one_minus_gamma", 0.001, 0.1, log=True),
        "trace_lambda": trial.suggest_categorical("trace_lambda", [0.0, 0.5, 0.8, 0.9, 0.95]),
        "trace_kind": trial.suggest_categorical("trace_kind", ["accumulating", "replacing"]),
        "q_init": trial.suggest_categorical("q_init", [0.0, 1.0, 10.0, 100.0]),
        "exploration_initial_eps": trial.suggest_float("exploration_initial_eps", 0.0, 0.3),
        "exploration_fraction": trial.suggest_float("exploration_fraction", 0.0, 0.5),
        "rule_base": trial.suggest_categorical("rule_base", sampled_rule_bases()),
    }
    if params["rule_base"] == "uniform":
        params["grid"] = trial.suggest_int("grid", 3, 12)
    else:
        params["max_rules"] = trial.suggest_categorical("max_rules", list(SAMPLED_BUDGETS))
        params["expansion_policy"] = trial.suggest_categorical("expansion_policy", ["td_error", "variance"])
    return convert_hfql_params(params)


def convert_hfql_params(sampled: dict[str, Any]) -> dict[str, Any]:
    """A trial's raw parameters (as Optuna stores them) as HFQL constructor arguments."""
    params = dict(sampled)
    if "one_minus_gamma" in params:
        params["gamma"] = 1.0 - params.pop("one_minus_gamma")
    rule_base = params.pop("rule_base", None)
    if rule_base == "uniform":
        params["max_rules"] = None  # a uniform grid at every input count (the default grows past two)
        params.pop("expansion_policy", None)
    elif rule_base == "grown":
        params.pop("grid", None)
    return params


def register() -> None:
    """Add HFQL to the zoo's tables: ``ALGOS["hfql"]``, its Optuna sampler and its trial converter."""
    try:
        from rl_zoo3 import hyperparams_opt, utils
    except ImportError as error:  # pragma: no cover - depends on the install
        raise ImportError(
            'the zoo entry points need RL Baselines3 Zoo: pip install "sb3-hfql[zoo]"'
        ) from error

    import sb3_hfql  # noqa: F401  (registers the sb3_hfql/ env ids)
    from sb3_hfql import HFQL

    utils.ALGOS[ALGO] = HFQL
    hyperparams_opt.HYPERPARAMS_SAMPLER[ALGO] = sample_hfql_params
    hyperparams_opt.HYPERPARAMS_CONVERTER[ALGO] = convert_hfql_params  # type: ignore[assignment]


def check_tuning_settings(trial_seeds: Any, eval_episodes: Any) -> None:
    """Refuse a tuning objective that would pick lucky trials (too few seeds or episodes)."""
    if isinstance(trial_seeds, bool) or not isinstance(trial_seeds, int):
        raise ValueError(f"{TRIAL_SEEDS_FLAG} must be a whole number, got {trial_seeds!r}")
    if not MIN_TRIAL_SEEDS <= trial_seeds <= MAX_TRIAL_SEEDS:
        raise ValueError(
            f"{TRIAL_SEEDS_FLAG} must be between {MIN_TRIAL_SEEDS} and {MAX_TRIAL_SEEDS} (training seeds "
            f"0 .. n-1; the median of fewer seeds picks lucky trials), got {trial_seeds}"
        )
    if isinstance(eval_episodes, bool) or not isinstance(eval_episodes, int):
        raise ValueError(f"--eval-episodes must be a whole number, got {eval_episodes!r}")
    if not MIN_EVAL_EPISODES <= eval_episodes <= MAX_EVAL_EPISODES:
        raise ValueError(
            f"--eval-episodes must be between {MIN_EVAL_EPISODES} and {MAX_EVAL_EPISODES} when tuning HFQL "
            f"(a trial is scored on held-out episodes; {DEFAULT_EVAL_EPISODES} if not given), got {eval_episodes}"
        )


def evaluate_on_seeds(
    model: Any, env: Any, n_episodes: int, seed_base: int = TUNING_EVAL_SEED_BASE
) -> list[float]:
    """Greedy episode returns on a one-env VecEnv, episode k reset with env seed ``seed_base + k``."""
    if getattr(env, "num_envs", 1) != 1:
        raise ValueError(f"evaluate_on_seeds needs a VecEnv of one env, got {env.num_envs}")
    returns = []
    for k in range(n_episodes):
        env.seed(seed_base + k)
        obs = env.reset()
        total, done = 0.0, False
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, rewards, dones, _ = env.step(action)
            total += float(rewards[0])
            done = bool(dones[0])
        returns.append(total)
    return returns


def experiment_manager_class(trial_seeds: int = DEFAULT_TRIAL_SEEDS) -> type:
    """The zoo's ``ExperimentManager`` with HFQL's tuning objective (other algorithms keep the zoo's).

    A trial's value is the median, over training seeds 0 .. ``trial_seeds``-1, of the mean return on
    ``n_eval_episodes`` greedy episodes on env seeds 500, 501, ... after the full budget. After each
    seed the running median is reported to Optuna (step = seeds done), so the zoo's pruner can stop
    a poor trial after its first seed. Each trial stores ``seed_scores``, ``training_seeds`` and
    ``eval_env_seeds`` as user attributes.
    """
    register()
    import optuna
    from rl_zoo3.exp_manager import ExperimentManager
    from rl_zoo3.hyperparams_opt import HYPERPARAMS_SAMPLER
    from rl_zoo3.utils import ALGOS, get_callback_list

    check_tuning_settings(trial_seeds, DEFAULT_EVAL_EPISODES)

    class HFQLExperimentManager(ExperimentManager):
        n_trial_seeds = trial_seeds

        def objective(self, trial: optuna.Trial) -> float:
            if self.algo != ALGO:
                return super().objective(trial)
            check_tuning_settings(self.n_trial_seeds, self.n_eval_episodes)
            kwargs = self._hyperparams.copy()
            sampled = HYPERPARAMS_SAMPLER[self.algo](trial, self.n_actions, self.n_envs, {})
            kwargs.update(sampled)
            seeds = list(range(self.n_trial_seeds))
            trial.set_user_attr("training_seeds", seeds)
            trial.set_user_attr(
                "eval_env_seeds", [TUNING_EVAL_SEED_BASE, TUNING_EVAL_SEED_BASE + self.n_eval_episodes - 1]
            )
            scores: list[float] = []
            for seed in seeds:
                scores.append(self.score_seed(dict(kwargs), seed, sampled))
                trial.set_user_attr("seed_scores", list(scores))
                trial.report(statistics.median(scores), len(scores))
                if len(scores) < len(seeds) and trial.should_prune():
                    raise optuna.exceptions.TrialPruned()
            return float(statistics.median(scores))

        def score_seed(self, kwargs: dict[str, Any], seed: int, sampled: dict[str, Any]) -> float:
            """Train one model with training seed ``seed`` for the whole budget; its held-out mean return."""
            env = self.create_envs(self.n_envs, no_log=True)
            eval_env = self.create_envs(n_envs=1, eval_env=True)
            try:
                # Built inside the guard: a rule base the memory cap refuses prunes the trial.
                model = ALGOS[self.algo](
                    env=env, tensorboard_log=None, seed=seed, verbose=0, device=self.device, **kwargs
                )
                model.learn(
                    self.n_timesteps, callback=get_callback_list({"callback": self.specified_callbacks})
                )
                return float(statistics.fmean(evaluate_on_seeds(model, eval_env, self.n_eval_episodes)))
            except (AssertionError, ValueError, MemoryError) as error:
                print(f"{error}\nSampled hyperparams: {sampled}", file=sys.stderr)
                raise optuna.exceptions.TrialPruned() from error
            finally:
                env.close()
                eval_env.close()

    return HFQLExperimentManager


def tuning_argv(argv: Sequence[str]) -> tuple[list[str], int]:
    """The zoo's argv without our ``--trial-seeds N`` (returned apart), with ``--eval-episodes 20``
    added when ``-optimize`` is given without it (for HFQL; other ``--algo`` values are left alone)."""
    args = list(argv)
    trial_seeds: Any = DEFAULT_TRIAL_SEEDS
    for i, arg in enumerate(args):
        if arg == TRIAL_SEEDS_FLAG or arg.startswith(TRIAL_SEEDS_FLAG + "="):
            if "=" in arg:
                text, drop = arg.split("=", 1)[1], 1
            elif i + 1 < len(args) and not args[i + 1].startswith("-"):
                text, drop = args[i + 1], 2
            else:
                raise ValueError(
                    f"{TRIAL_SEEDS_FLAG} needs a number of training seeds, e.g. {TRIAL_SEEDS_FLAG} 3"
                )
            try:
                trial_seeds = int(text)
            except ValueError:
                raise ValueError(f"{TRIAL_SEEDS_FLAG} must be a whole number, got {text!r}") from None
            del args[i : i + drop]
            break
    flags = {a.split("=", 1)[0] for a in args}
    algo = args[args.index("--algo") + 1] if "--algo" in args[:-1] else ALGO
    # Another algorithm run through sb3-hfql-zoo keeps the zoo's objective and its defaults.
    optimizing = algo == ALGO and bool(flags & {"-optimize", "--optimize-hyperparameters"})
    if optimizing and "--eval-episodes" not in flags:
        args += ["--eval-episodes", str(DEFAULT_EVAL_EPISODES)]
    episodes: Any = DEFAULT_EVAL_EPISODES
    if optimizing:
        for i, arg in enumerate(args):
            if arg.startswith("--eval-episodes="):
                episodes = arg.split("=", 1)[1]
            elif arg == "--eval-episodes" and i + 1 < len(args):
                episodes = args[i + 1]
        try:
            episodes = int(episodes)
        except ValueError:
            pass  # check_tuning_settings names it
    check_tuning_settings(trial_seeds, episodes)
    return args, trial_seeds


def zoo_argv(argv: Sequence[str], with_config: bool = True) -> list[str]:
    """The zoo's argv with ``--algo hfql`` (and the packaged ``--conf-file``) added when not given."""
    args = list(argv)
    flags = {a.split("=", 1)[0] for a in args}
    if "--algo" not in flags:
        args = ["--algo", ALGO, *args]
    algo = args[args.index("--algo") + 1] if "--algo" in args else ALGO
    if with_config and algo == ALGO and not flags & {"--conf-file", "-conf"}:
        args += ["--conf-file", str(default_config())]
    return args


def _run(entry: Callable[[], object], args: list[str], program: str) -> None:
    saved = sys.argv
    sys.argv = [program, *args]
    try:
        entry()
    finally:
        sys.argv = saved


def main(argv: Sequence[str] | None = None) -> None:
    """``sb3-hfql-zoo``: the zoo's ``train()`` (and ``-optimize``) with HFQL as ``--algo hfql``."""
    register()
    import rl_zoo3.train
    from rl_zoo3.train import train

    try:
        args, trial_seeds = tuning_argv(sys.argv[1:] if argv is None else argv)
    except ValueError as error:
        raise SystemExit(f"sb3-hfql-zoo: {error}") from None
    saved = rl_zoo3.train.ExperimentManager
    rl_zoo3.train.ExperimentManager = experiment_manager_class(trial_seeds)  # type: ignore[misc,assignment]
    try:
        _run(train, zoo_argv(args), "sb3-hfql-zoo")
    finally:
        rl_zoo3.train.ExperimentManager = saved  # type: ignore[misc]


def enjoy_main(argv: Sequence[str] | None = None) -> None:
    """``sb3-hfql-zoo-enjoy``: the zoo's ``enjoy()`` (replay a trained agent) with HFQL registered."""
    register()
    from rl_zoo3.enjoy import enjoy

    args = zoo_argv(sys.argv[1:] if argv is None else argv, with_config=False)
    _run(enjoy, args, "sb3-hfql-zoo-enjoy")


def record_video_main(argv: Sequence[str] | None = None) -> None:
    """``sb3-hfql-zoo-record-video``: the zoo's ``rl_zoo3.record_video`` script (a video of a trained
    agent, through ``VecVideoRecorder``) with HFQL registered. The zoo runs it as a script, so it
    runs here as ``__main__`` of that module."""
    register()
    import runpy

    args = zoo_argv(sys.argv[1:] if argv is None else argv, with_config=False)
    _run(
        lambda: runpy.run_module("rl_zoo3.record_video", run_name="__main__"),
        args,
        "sb3-hfql-zoo-record-video",
    )


__all__ = [
    "ALGO",
    "convert_hfql_params",
    "default_config",
    "enjoy_main",
    "evaluate_on_seeds",
    "experiment_manager_class",
    "main",
    "record_video_main",
    "register",
    "sample_hfql_params",
    "tuning_argv",
    "zoo_argv",
]


if __name__ == "__main__":  # pragma: no cover
    main()
