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
which picks lucky trials. The sampler also tries the learner levers named in the environment
variable ``SB3_HFQL_ZOO_LEVERS`` (some of ``step_size_decay``, ``exploration_visits``, ``replay``,
``action_centres``, comma-separated; none by default), each with its off value among its choices.
``--storage`` shares one study between machines as for any zoo algorithm. The model is written
where the zoo writes it: ``<log-folder>/hfql/<env>_<run>/<env>.zip`` (a "/" in the env id becomes
"-"); load it with ``HFQL.load``. Requires ``pip install "sb3-hfql[zoo]"``.

Hyperparameter files are read as data. rl_zoo3 runs ``eval`` on some string values
(``policy_kwargs``, ``normalize``, ``monitor_kwargs``, ``replay_buffer_class``,
``replay_buffer_kwargs``), imports and instantiates others (``callback``, ``env_wrapper``,
``vec_env_wrapper``, a dotted ``policy``), runs ``exec`` on a ``.py`` ``--conf-file`` and imports a
module name given as one. The entry points refuse all of these in a ``--conf-file`` (and in a
trial loaded from an Optuna ``--storage``) with a ValueError naming the key, unless
``--trust-config`` is given; strings that are Python literals (``"{'norm_obs': True}"``) are
read with ``ast.literal_eval`` instead. The packaged file is trusted (its ``env_wrapper``
entries name sb3_hfql's own wrappers). ``sb3-hfql-zoo-enjoy`` reads the run's ``config.yml`` and
``args.yml`` with a loader that builds plain data only (and what rl_zoo3 itself writes there),
and refuses a pickled ``vecnormalize.pkl`` unless ``--trust-config`` is given.
"""

from __future__ import annotations

import ast
import contextlib
import os
import stat
import statistics
import sys
import warnings
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from sb3_hfql.hyperparams import HYPERPARAMS_FILE
from sb3_hfql.wrappers import names_only_own_wrappers

ALGO = "hfql"

# The rule-base budgets the sampler chooses from when it grows a rule base.
SAMPLED_BUDGETS = (100, 300, 1000, 3000)
# Which kinds of rule base the sampler tries: "uniform,grown" (the default) or one of them. The zoo
# builds each trial's model outside the guard that prunes failed trials, so a uniform grid that the
# memory cap refuses (12 sets on each of 8 inputs: 12^8 rules) ends the study; on many inputs,
# set SB3_HFQL_ZOO_RULE_BASES=grown.
RULE_BASES_VARIABLE = "SB3_HFQL_ZOO_RULE_BASES"
RULE_BASE_KINDS = ("uniform", "grown")
# The learner levers (HFQL options that are ours, not the paper's) the sampler also tries, off by
# default: SB3_HFQL_ZOO_LEVERS names some of SAMPLED_LEVERS, comma-separated. Each lever's choices
# include its off value, so a joint search can still turn it off. action_centres is for Box actions
# only (HFQL refuses it on a Discrete one, which would end the zoo's study).
LEVERS_VARIABLE = "SB3_HFQL_ZOO_LEVERS"
SAMPLED_LEVERS: dict[str, dict[str, tuple]] = {
    "step_size_decay": {"step_size_decay": (0.0, 0.25, 0.5, 0.8)},
    "exploration_visits": {"exploration_visits": (0.0, 1.0, 10.0, 100.0)},
    "replay": {"replay_steps": (0, 1, 2, 4), "replay_buffer_size": (1_000, 5_000, 20_000)},
    "action_centres": {"action_centres": (3, 5, 7)},
    # None: the greedy policy acts on q itself (Pendulum-v1's section: 2000)
    "q_average_steps": {"q_average_steps": (None, 1_000, 2_000, 5_000, 20_000)},
}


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


def sampled_levers(text: str | None = None) -> list[str]:
    """The learner levers ``sample_hfql_params`` also samples: those ``text`` names, by default
    ``SB3_HFQL_ZOO_LEVERS``'s (none if unset)."""
    text = os.environ.get(LEVERS_VARIABLE, "") if text is None else text
    levers = [lever.strip() for lever in text.split(",") if lever.strip()]
    unknown = [lever for lever in levers if lever not in SAMPLED_LEVERS]
    if unknown or len(set(levers)) != len(levers):
        raise ValueError(
            f"{LEVERS_VARIABLE} must name some of {list(SAMPLED_LEVERS)}, comma-separated and each once "
            f"(or be empty: no lever); got {text!r}"
        )
    return levers


def _suggest_levers(trial: Any, levers: list[str]) -> dict[str, Any]:
    params: dict[str, Any] = {}
    for lever in levers:
        if lever == "replay":
            replay = SAMPLED_LEVERS["replay"]
            params["replay_steps"] = trial.suggest_categorical("replay_steps", list(replay["replay_steps"]))
            if params["replay_steps"]:  # no buffer to size when replay is off
                sizes = list(replay["replay_buffer_size"])
                params["replay_buffer_size"] = trial.suggest_categorical("replay_buffer_size", sizes)
            continue
        ((name, values),) = SAMPLED_LEVERS[lever].items()
        params[name] = trial.suggest_categorical(name, list(values))
    return params


def default_config() -> Path:
    """The packaged hyperparameter file (RL Zoo format), used unless ``--conf-file`` is given."""
    return HYPERPARAMS_FILE


def sample_hfql_params(trial: Any, n_actions: int, n_envs: int, additional_args: dict) -> dict[str, Any]:
    """Optuna's suggestions for HFQL (the zoo's sampler signature): learning rate, discount, traces,
    optimism, exploration, a uniform or a grown rule base, and the levers ``SB3_HFQL_ZOO_LEVERS``
    names (:data:`SAMPLED_LEVERS`). Returns HFQL constructor arguments."""
    return _sample(trial, sampled_levers())  # refuse a bad variable before the first suggestion


def _sample(trial: Any, levers: list[str]) -> dict[str, Any]:
    params: dict[str, Any] = {
        "learning_rate": trial.suggest_float("learning_rate", 0.01, 0.5, log=True),
        "one_minus_gamma": trial.suggest_float("one_minus_gamma", 0.001, 0.2, log=True),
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
    params.update(_suggest_levers(trial, levers))
    return convert_hfql_params(params)


# The sampled settings a section must give explicitly to be enqueued (HFQL resolves some defaults later).
_ENQUEUED = (
    "learning_rate", "gamma", "trace_lambda", "trace_kind", "q_init",
    "exploration_initial_eps", "exploration_fraction", "max_rules",
)  # fmt: skip
_LEVERS_OFF = {
    "step_size_decay": 0.0,
    "exploration_visits": 0.0,
    "action_centres": 3,
    "q_average_steps": None,
}


def sampler_params(hfql_args: Mapping[str, Any], levers: Sequence[str] = ()) -> dict[str, Any]:
    """HFQL arguments (a section of hfql.yml) as the sampler's raw parameters: the inverse of
    :func:`convert_hfql_params`, to enqueue a known section as a study's first trial.

    :raises ValueError: naming the setting, when one is missing, outside the sampler's choices or
        ranges, or not sampled at all
    """
    import optuna

    args = dict(hfql_args)
    missing = [key for key in _ENQUEUED if key not in args]
    if missing:
        raise ValueError(f"a section to enqueue must give {missing} explicitly (they are sampled)")
    raw = {key: args[key] for key in _ENQUEUED if key not in ("gamma", "max_rules")}
    raw["one_minus_gamma"] = 1.0 - float(args["gamma"])
    if args["max_rules"] is None:
        raw.update(rule_base="uniform", grid=args.get("grid"))
    else:
        raw.update(
            rule_base="grown", max_rules=args["max_rules"], expansion_policy=args.get("expansion_policy")
        )
    for lever in levers:
        if lever == "replay":
            raw["replay_steps"] = int(args.get("replay_steps", 1)) if args.get("replay_buffer_size", 0) else 0
            if raw["replay_steps"]:
                raw["replay_buffer_size"] = args["replay_buffer_size"]
        else:
            value = args.get(lever)
            raw[lever] = _LEVERS_OFF[lever] if value is None else value
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # Optuna warns, and goes on, when a fixed value is out of range
        try:
            back = _sample(optuna.trial.FixedTrial(raw), list(levers))
        except (ValueError, UserWarning) as error:
            raise ValueError(f"the section is outside the sampler's space: {error}") from None
    off = {"replay_steps": 1, "replay_buffer_size": 0, **_LEVERS_OFF}
    unsampled = [
        key
        for key, value in args.items()
        if key not in back and not (key in off and value in (off[key], None))
    ]
    if unsampled:
        raise ValueError(
            f"the section sets {unsampled}, which the sampler does not sample (levers: {list(levers)})"
        )
    return raw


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
    if params.get("replay_steps") == 0:  # replay off: HFQL's defaults (no buffer, one step)
        params.pop("replay_steps")
        params.pop("replay_buffer_size", None)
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


# -- hyperparameter files read as data ------------------------------------------------------------
TRUST_FLAG = "--trust-config"
# Keys whose string values rl_zoo3 (2.x) runs with eval(); a Python literal is read as data instead.
EVALUATED_KEYS = ("policy_kwargs", "replay_buffer_kwargs", "monitor_kwargs", "normalize")
# Keys whose values rl_zoo3 imports by name and instantiates (with the listed keyword arguments).
IMPORTED_KEYS = ("callback", "env_wrapper", "vec_env_wrapper", "replay_buffer_class")


# How each evaluated key is written as data instead, for the error messages.
_DATA_EXAMPLES = {
    "policy_kwargs": "{net_arch: [64, 64]}",
    "replay_buffer_kwargs": "{handle_timeout_termination: true}",
    "monitor_kwargs": "{info_keywords: [is_success]}",
    "normalize": "{norm_obs: true, norm_reward: false}",
}


class UntrustedConfigError(ValueError):
    """A hyperparameter file asks rl_zoo3 to run code, and ``--trust-config`` was not given."""


def _refuse(source: str, key: str, value: Any, does: str, fix: str) -> UntrustedConfigError:
    shown = repr(value)
    shown = shown if len(shown) <= 80 else shown[:77] + "..."
    return UntrustedConfigError(
        f"{source}: {key}={shown} would make rl_zoo3 {does}; {fix}, or pass {TRUST_FLAG} if you "
        f"trust this file"
    )


def data_only_hyperparameters(
    hyperparams: Mapping[str, Any], source: str, trusted: Iterable[str] = ()
) -> dict[str, Any]:
    """``hyperparams`` with every value rl_zoo3 would turn into code refused (UntrustedConfigError,
    naming the key and the fix) and every Python-literal string of an evaluated key replaced by the
    data it spells (so rl_zoo3 has nothing to ``eval``). The ``trusted`` keys (values from the
    packaged file or the command line) are left as they are."""
    trusted = set(trusted)
    checked = dict(hyperparams)
    for key, value in hyperparams.items():
        if key in trusted:
            continue
        if (
            key in IMPORTED_KEYS
            and value is not None
            and not (key == "env_wrapper" and names_only_own_wrappers(value))
        ):
            raise _refuse(
                source,
                key,
                value,
                "import and run the code it names",
                f"remove {key} (register your wrapper or callback in code instead)",
            )
        if key == "policy" and isinstance(value, str) and "." in value:
            raise _refuse(source, key, value, "import the module it names", "use policy: FuzzyPolicy")
        if key in EVALUATED_KEYS and isinstance(value, str):
            try:
                literal = ast.literal_eval(value)
            except (ValueError, TypeError, SyntaxError, MemoryError, RecursionError):
                raise _refuse(
                    source,
                    key,
                    value,
                    "run it with eval()",
                    f"write {key} as YAML data (e.g. {key}: {_DATA_EXAMPLES[key]})",
                ) from None
            if key == "normalize" and isinstance(literal, bool):
                checked[key] = literal
            elif isinstance(literal, dict):
                checked[key] = literal
            else:
                raise _refuse(source, key, value, "run it with eval()", f"write {key} as a YAML mapping")
    return checked


def is_packaged_config(config: Any) -> bool:
    """Whether ``config`` names the hyperparameter file shipped in the package (trusted)."""
    try:
        return Path(str(config)).resolve() == default_config().resolve()
    except (OSError, ValueError):
        return False


def check_config_path(config: Any) -> None:
    """Refuse a ``--conf-file`` that rl_zoo3 would execute (``.py``) or import (a module name), or
    that is not a regular file (a FIFO would block, /dev/zero would fill memory)."""
    name = str(config)
    if not name.endswith((".yml", ".yaml")):
        does = "run it with exec()" if name.endswith(".py") else "import it as a Python module"
        raise UntrustedConfigError(
            f"--conf-file {name!r}: rl_zoo3 would {does}; give a .yml/.yaml file, or pass "
            f"{TRUST_FLAG} if you trust this code"
        )
    try:
        mode = os.stat(name).st_mode
    except FileNotFoundError:
        raise UntrustedConfigError(f"--conf-file {name!r} does not exist") from None
    except OSError as error:
        raise UntrustedConfigError(f"--conf-file {name!r} cannot be read ({error.strerror})") from None
    if not stat.S_ISREG(mode):
        raise UntrustedConfigError(f"--conf-file {name!r} is not a regular file (a folder, FIFO or device?)")


def _guarded_read_hyperparameters(original: Callable) -> Callable:
    """rl_zoo3's ``ExperimentManager.read_hyperparameters`` with the file checked before rl_zoo3
    reads it and the merged hyperparameters (file, Optuna trial, command line) checked after."""
    from sb3_hfql.files.safe_yaml import read_yaml_file

    def read_hyperparameters(self: Any) -> tuple[dict[str, Any], dict[str, Any]]:
        packaged = is_packaged_config(self.config)
        section: dict[str, Any] = {}
        if packaged:
            sections = read_yaml_file(self.config)
            for name in (self.env_name.gym_id, "default"):
                if isinstance(sections, dict) and isinstance(sections.get(name), dict):
                    section = sections[name]
                    break
        else:
            check_config_path(self.config)
            read_yaml_file(self.config, f"--conf-file {self.config}")  # sizes, aliases and depth capped
        hyperparams, saved = original(self)
        given = self.custom_hyperparams or {}  # typed on the command line: the user's own
        trusted = {key for key, value in given.items() if hyperparams.get(key) is value}
        trusted |= {key for key, value in section.items() if key in hyperparams and hyperparams[key] == value}
        source = f"hyperparameters for {self.env_name.gym_id} in {self.config}"
        if self.storage and self.study_name:
            source += f" (or the Optuna trial from {self.storage})"
        hyperparams.update(data_only_hyperparameters(hyperparams, source, trusted))
        return hyperparams, saved

    return read_hyperparameters


class _ZooDataLoader(yaml.SafeLoader):
    """SafeLoader that also reads what rl_zoo3 writes with ``yaml.dump`` into a run folder
    (OrderedDict, tuple, EnvironmentName) as plain data; any other Python tag is refused."""


def _ordered_dict(loader: yaml.SafeLoader, node: Any) -> dict:
    pairs = loader.construct_sequence(
        node.value[0] if isinstance(node, yaml.SequenceNode) else node, deep=True
    )
    return {key: value for key, value in pairs}


def _environment_name(loader: yaml.SafeLoader, node: Any) -> str:
    mapping = loader.construct_mapping(node, deep=True)
    args = mapping.get("args") or [""]
    return str(args[0])


_ZooDataLoader.add_constructor("tag:yaml.org,2002:python/object/apply:collections.OrderedDict", _ordered_dict)


def _tuple(loader: yaml.SafeLoader, node: Any) -> tuple:
    return tuple(loader.construct_sequence(node, deep=True))


_ZooDataLoader.add_constructor("tag:yaml.org,2002:python/tuple", _tuple)
for _name in ("huggingface_sb3.naming_schemes.EnvironmentName", "rl_zoo3.utils.EnvironmentName"):
    _ZooDataLoader.add_constructor(f"tag:yaml.org,2002:python/object/new:{_name}", _environment_name)


def read_run_yaml(stream: Any, Loader: Any = None) -> Any:  # noqa: N803 - yaml.load's signature
    """``yaml.load`` for a run folder's ``config.yml`` and ``args.yml``: plain data only."""
    try:
        return yaml.load(stream, Loader=_ZooDataLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.constructor.ConstructorError as error:
        name = getattr(stream, "name", "a run file")
        raise UntrustedConfigError(
            f"{name} holds a Python object ({error.problem}); pass {TRUST_FLAG} if you trust this run folder"
        ) from None


def saved_hyperparams_as_data(
    stats_path: str, norm_reward: bool = False, test_mode: bool = False
) -> tuple[dict[str, Any], str | None]:
    """rl_zoo3's ``get_saved_hyperparams`` (for ``enjoy``) reading ``config.yml`` as data: no
    Python objects, nothing evaluated or imported but sb3_hfql's wrappers, and no pickled
    ``vecnormalize.pkl`` (a run that normalised needs ``--trust-config``)."""
    if not os.path.isdir(stats_path):
        return {}, None
    config_file = os.path.join(stats_path, "config.yml")
    hyperparams: dict[str, Any] = {}
    if os.path.isfile(config_file):
        with open(config_file) as file:
            loaded = read_run_yaml(file)
        if not isinstance(loaded, dict):
            raise UntrustedConfigError(f"{config_file} is not a mapping of hyperparameters")
        hyperparams = data_only_hyperparameters(loaded, config_file)
        normalize = hyperparams.get("normalize", False)
    else:
        normalize = os.path.isfile(os.path.join(stats_path, "obs_rms.pkl"))
    if normalize:
        raise UntrustedConfigError(
            f"{stats_path}: the run normalised its observations, and rl_zoo3 would unpickle its "
            f"vecnormalize.pkl (unpickling runs code); pass {TRUST_FLAG} if you trust this run folder"
        )
    hyperparams["normalize"] = False
    return hyperparams, stats_path


@contextlib.contextmanager
def config_guards() -> Iterator[None]:
    """rl_zoo3 patched for the block so that hyperparameter files and run folders are read as data."""
    import types

    from rl_zoo3 import enjoy
    from rl_zoo3.exp_manager import ExperimentManager

    read = ExperimentManager.read_hyperparameters
    saved, enjoy_yaml = enjoy.get_saved_hyperparams, enjoy.yaml
    ExperimentManager.read_hyperparameters = _guarded_read_hyperparameters(read)  # type: ignore[method-assign]
    enjoy.get_saved_hyperparams = saved_hyperparams_as_data
    enjoy.yaml = types.SimpleNamespace(load=read_run_yaml, UnsafeLoader=None)  # type: ignore[assignment]
    try:
        yield
    finally:
        ExperimentManager.read_hyperparameters = read  # type: ignore[method-assign]
        enjoy.get_saved_hyperparams, enjoy.yaml = saved, enjoy_yaml


def split_trust_flag(argv: Sequence[str]) -> tuple[list[str], bool]:
    """``argv`` without ``--trust-config``, and whether it was there."""
    args = list(argv)
    return [a for a in args if a != TRUST_FLAG], TRUST_FLAG in args


def _run(entry: Callable[[], object], args: list[str], program: str) -> None:
    saved = sys.argv
    sys.argv = [program, *args]
    try:
        entry()
    finally:
        sys.argv = saved


def main(argv: Sequence[str] | None = None) -> None:
    """``sb3-hfql-zoo``: the zoo's ``train()`` (and ``-optimize``) with HFQL as ``--algo hfql``.
    ``--trust-config`` lets rl_zoo3 run the code a ``--conf-file`` names (see the module's notes)."""
    register()
    import rl_zoo3.train
    from rl_zoo3.train import train

    args, trust = split_trust_flag(sys.argv[1:] if argv is None else argv)
    try:
        args, trial_seeds = tuning_argv(args)
    except ValueError as error:
        raise SystemExit(f"sb3-hfql-zoo: {error}") from None
    saved = rl_zoo3.train.ExperimentManager
    rl_zoo3.train.ExperimentManager = experiment_manager_class(trial_seeds)  # type: ignore[misc,assignment]
    try:
        with contextlib.nullcontext() if trust else config_guards():
            _run(train, zoo_argv(args), "sb3-hfql-zoo")
    finally:
        rl_zoo3.train.ExperimentManager = saved  # type: ignore[misc]


def enjoy_main(argv: Sequence[str] | None = None) -> None:
    """``sb3-hfql-zoo-enjoy``: the zoo's ``enjoy()`` (replay a trained agent) with HFQL registered.
    ``--trust-config`` lets rl_zoo3 read the run folder's files its own way (unpickling included)."""
    register()
    from rl_zoo3.enjoy import enjoy

    args, trust = split_trust_flag(sys.argv[1:] if argv is None else argv)
    with contextlib.nullcontext() if trust else config_guards():
        _run(enjoy, zoo_argv(args, with_config=False), "sb3-hfql-zoo-enjoy")


def record_video_main(argv: Sequence[str] | None = None) -> None:
    """``sb3-hfql-zoo-record-video``: the zoo's ``rl_zoo3.record_video`` script (a video of a trained
    agent, through ``VecVideoRecorder``) with HFQL registered. The zoo runs it as a script, so it
    runs here as ``__main__`` of that module. It reads the run folder with PyYAML's UnsafeLoader,
    so it runs only with ``--trust-config``."""
    register()
    import runpy

    args, trust = split_trust_flag(sys.argv[1:] if argv is None else argv)
    if not trust and not {"-h", "--help"} & set(args):
        raise SystemExit(
            f"sb3-hfql-zoo-record-video: rl_zoo3's record_video reads the run folder's config.yml and "
            f"args.yml with PyYAML's UnsafeLoader, which can run code a planted file names; pass "
            f"{TRUST_FLAG} to record a run folder you made yourself (or use sb3-hfql-zoo-enjoy, which "
            f"reads the folder as data)"
        )
    args = zoo_argv(args, with_config=False)
    _run(
        lambda: runpy.run_module("rl_zoo3.record_video", run_name="__main__"),
        args,
        "sb3-hfql-zoo-record-video",
    )


__all__ = [
    "ALGO",
    "TRUST_FLAG",
    "UntrustedConfigError",
    "check_config_path",
    "config_guards",
    "data_only_hyperparameters",
    "read_run_yaml",
    "saved_hyperparams_as_data",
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
