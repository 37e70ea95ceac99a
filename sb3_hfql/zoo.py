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

``-optimize`` samples HFQL's learning settings and rule base with :func:`sample_hfql_params`;
``--storage`` shares one study between machines as for any zoo algorithm. The model is written
where the zoo writes it: ``<log-folder>/hfql/<env>_<run>/<env>.zip`` (a "/" in the env id becomes
"-"); load it with ``HFQL.load``. Requires ``pip install "sb3-hfql[zoo]"``.
"""

from __future__ import annotations

import os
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
    from rl_zoo3.train import train

    _run(train, zoo_argv(sys.argv[1:] if argv is None else argv), "sb3-hfql-zoo")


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
    "main",
    "record_video_main",
    "register",
    "sample_hfql_params",
    "zoo_argv",
]


if __name__ == "__main__":  # pragma: no cover
    main()
