"""The ``sb3-hfql`` command line: train, evaluate, rules, plot, export.

``main(argv)`` returns the exit code (0 success, 2 usage or input errors, 130 interrupted)
and never raises SystemExit, so tests can call it in-process. Errors the user can fix
(unknown env, missing file, bad flag or value) print one line to stderr and return 2.
"""

from __future__ import annotations

import argparse
import difflib
import math
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from sb3_hfql.config import SETTINGS, SORT_KEYS, ZOO_RUN_KEYS, Setting

PROG = "sb3-hfql"

EPILOG = """\
examples:
  sb3-hfql train MountainCarContinuous-v0 --steps 50000 --progress-bar --output runs/mcc
  sb3-hfql train sb3_hfql/PaperMountainCar-v0 --variant HFQL --max-rules 100 --steps 200000
  sb3-hfql train MountainCar-v0 --tuned --output runs/mc
  sb3-hfql evaluate runs/mcc.zip MountainCarContinuous-v0 --episodes 20
  sb3-hfql rules runs/mcc.zip --sort-by visits --top 15 --input-names position,velocity --action-names push
  sb3-hfql plot runs/mcc.zip --output-dir runs/mcc_plots --input-names position,velocity
  sb3-hfql export runs/mcc.zip runs/mcc_export
  sb3-hfql compile

A MODEL is a .zip written by `train` (HFQL.save) or an export (.json + .npz) written by
`export` (pickle-free). Run `sb3-hfql COMMAND --help` for each command's options.
"""


class CLIError(Exception):
    """A problem the user can fix: printed as one line, exit code 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # argparse declares NoReturn: this raises
        raise CLIError(f"{self.prog}: error: {message} (see '{self.prog} --help')")


# Keys of an RL Zoo section that `train --config/--tuned` understands besides HFQL's arguments.
_RUN_KEYS = frozenset({"n_timesteps", "policy", "n_envs"})


# -- value parsers ---------------------------------------------------------------------------
def _int_list(text: str) -> int | tuple[int, ...]:
    """``7`` -> 7, ``7,5`` -> (7, 5)."""
    try:
        values = tuple(int(part) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected an integer or a comma-separated list, got {text!r}"
        ) from None
    return values[0] if len(values) == 1 else values


def _optional_int(text: str) -> int | str | None:
    if text.lower() in ("none", "uniform"):
        return None
    if text.lower() == "auto":
        return "auto"
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, 'none' or 'auto', got {text!r}") from None


def _yes_no(text: str) -> bool:
    if text.lower() in ("yes", "true", "1", "on"):
        return True
    if text.lower() in ("no", "false", "0", "off"):
        return False
    raise argparse.ArgumentTypeError(f"expected yes or no, got {text!r}")


def _optional_window(text: str) -> int | None:
    return None if text.lower() == "none" else _whole_number(text)


def _whole_number(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None


MAX_N_ENVS = 256  # each env is a Python object stepped in turn; more is a typo, not a speed-up


def _env_count(text: str) -> int:
    value = _positive_int(text)
    if value > MAX_N_ENVS:
        raise argparse.ArgumentTypeError(f"expected at most {MAX_N_ENVS} environments, got {value}")
    return value


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


def _seed(text: str) -> int:
    from sb3_hfql.config import check_seed

    try:
        value = check_seed(int(text))
    except ValueError as error:
        raise argparse.ArgumentTypeError(
            str(error) if text.lstrip("-").isdigit() else f"expected a whole number, got {text!r}"
        ) from None
    assert value is not None
    return value


def _finite_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def _names(text: str) -> list[str]:
    names = [part.strip() for part in text.split(",")]
    if not all(names):
        raise argparse.ArgumentTypeError(f"expected comma-separated names, got {text!r}")
    return names


def _assignment(text: str) -> tuple[str, Any]:
    from sb3_hfql.files.safe_yaml import load_yaml

    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    try:
        return key.strip(), load_yaml(value, what=f"the value of {key.strip()}")
    except ValueError as error:
        raise argparse.ArgumentTypeError(f"cannot read {text[:80]!r}: {error}") from None


# -- the parser --------------------------------------------------------------------------------
# `train`'s flags that are HFQL constructor arguments (--learning-rate for learning_rate, ...), made
# from sb3_hfql.config.SETTINGS, which imports neither torch nor numba, so `--help` stays light; HFQL
# checks every value again and its ValueError becomes the one-line error.
_FLAG_TYPES: dict[str, Any] = {
    "real": _finite_float,
    "whole": _whole_number,
    "counts": _int_list,
    "budget": _optional_int,
    "yes_no": _yes_no,
    "window": _optional_window,
}


def _flag_options(setting: Setting) -> dict[str, Any]:
    options: dict[str, Any] = {"help": setting.help}
    if setting.flag == "choice":
        options["choices"] = list(setting.choices)
    else:
        assert setting.flag is not None
        options["type"] = _FLAG_TYPES[setting.flag]
    if setting.metavar is not None:
        options["metavar"] = setting.metavar
    return options


_HYPER_OPTIONS: dict[str, dict[str, Any]] = {
    setting.name: _flag_options(setting) for setting in SETTINGS if setting.flag is not None
}


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog=PROG,
        description="Train, inspect and export Hierarchical Fuzzy Q-Learning (HFQL) agents "
        "(Waldock, Carse & Melhuish 2005) built on Stable-Baselines3.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    from sb3_hfql import __version__

    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    commands.required = True
    formatter = argparse.ArgumentDefaultsHelpFormatter

    train = commands.add_parser(
        "train",
        help="train an agent on a Gymnasium env and save it",
        description="Train HFQL on ENV and save the model (a .zip) plus Monitor logs of every episode. "
        "Hyperparameters come from --config, then from the flags (flags win); unset ones keep HFQL's defaults.",
        formatter_class=formatter,
        epilog="example: sb3-hfql train MountainCarContinuous-v0 --grid 7 --q-init 100 --steps 50000 "
        "--output runs/mcc",
    )
    train.add_argument(
        "env", metavar="ENV", help="a Gymnasium id, e.g. MountainCarContinuous-v0 or sb3_hfql/RobotNav-v0"
    )
    hyper = train.add_argument_group("hyperparameters (HFQL's defaults when not given)")
    for dest, options in _HYPER_OPTIONS.items():
        hyper.add_argument("--" + dest.replace("_", "-"), default=argparse.SUPPRESS, **options)
    hyper.add_argument(
        "--set",
        type=_assignment,
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="any other HFQL argument, value in YAML, e.g. --set 'observation_bounds=[[-1,-1],[1,1]]'",
    )
    run = train.add_argument_group("run")
    run.add_argument(
        "--config",
        metavar="FILE.yml",
        default=None,
        help="YAML of HFQL arguments; an RL Zoo file (sections per env id) uses ENV's section",
    )
    run.add_argument(
        "--tuned",
        action="store_true",
        help="start from the tuned settings shipped for ENV (sb3_hfql/hyperparams/hfql.yml), with "
        "the section's env_wrapper applied as the zoo applies it; --config and flags override them",
    )
    run.add_argument(
        "--rules-spec",
        metavar="FILE",
        default=None,
        help="start from hand-written rules (YAML/JSON; see sb3_hfql.rules.spec)",
    )
    run.add_argument(
        "--steps",
        type=_positive_int,
        default=None,
        help="environment steps (default: n_timesteps of --config, else 100000)",
    )
    run.add_argument("--seed", type=_seed, default=None, help="random seed, in [0, 2**32)")
    run.add_argument(
        "--n-envs", type=_env_count, default=None, help=f"parallel environments (1 to {MAX_N_ENVS})"
    )
    run.add_argument(
        "--output",
        default=None,
        metavar="PATH",
        help="where to save the model (.zip added); default hfql_<ENV>",
    )
    run.add_argument(
        "--monitor-dir",
        default=None,
        metavar="DIR",
        help="Monitor logs of the episodes; default <output>_monitor",
    )
    run.add_argument(
        "--checkpoint-freq",
        type=_positive_int,
        default=None,
        metavar="N",
        help="also save a checkpoint every N steps into <output>_checkpoints",
    )
    run.add_argument("--tensorboard-log", default=None, metavar="DIR", help="write TensorBoard logs here")
    run.add_argument("--progress-bar", action="store_true", help="show a progress bar")
    run.add_argument("--verbose", type=int, default=0, choices=[0, 1], help="1 prints SB3's training logs")

    evaluate = commands.add_parser(
        "evaluate",
        help="run a trained agent and report its returns",
        description="Run MODEL on ENV for --episodes episodes and print the mean and standard deviation of "
        "the return, the mean length, and the success rate (info['is_success'] where the env reports it, "
        "else: the episode terminated before the time limit).",
        formatter_class=formatter,
    )
    evaluate.add_argument("model", metavar="MODEL", help="a .zip from train, or an export (.json)")
    _add_key_file(evaluate, "verify MODEL, an export, with the key in this file (HMAC-SHA256)")
    evaluate.add_argument("env", metavar="ENV", help="Gymnasium id")
    evaluate.add_argument("--episodes", type=_positive_int, default=10)
    evaluate.add_argument("--seed", type=_seed, default=0, help="seed of the first reset, in [0, 2**32)")
    evaluate.add_argument(
        "--stochastic", action="store_true", help="explore as in training (default: greedy)"
    )
    evaluate.add_argument(
        "--tuned",
        action="store_true",
        help="wrap ENV in its tuned section's env_wrapper (if it names one), as `train --tuned` did",
    )

    rules = commands.add_parser(
        "rules",
        help="print the learned rules (IF ... THEN ...)",
        description="Print the alive rules of MODEL as IF ... THEN ... lines, or as a Markdown table.",
        formatter_class=formatter,
    )
    rules.add_argument("model", metavar="MODEL")
    _add_key_file(rules, "verify MODEL, an export, with the key in this file (HMAC-SHA256)")
    rules.add_argument("--markdown", action="store_true", help="a Markdown table instead of text")
    rules.add_argument(
        "--sort-by",
        default="index",
        choices=list(SORT_KEYS),
    )
    rules.add_argument("--top", type=_positive_int, default=None, metavar="N", help="only the first N rules")
    rules.add_argument("--min-visits", type=int, default=0, metavar="N")
    rules.add_argument("--input-names", type=_names, default=None, metavar="A,B,...")
    rules.add_argument(
        "--action-names",
        type=_names,
        default=None,
        metavar="A,B,...",
        help="Box: one name per action dimension; Discrete: one per action",
    )
    rules.add_argument("--numeric", action="store_true", help="numeric labels (≈ value) instead of words")

    plot = commands.add_parser(
        "plot",
        help="draw the partition, value surface, greedy actions and learning curve",
        description="Write partition.png, value.png, policy.png and, given Monitor logs, learning_curve.png.",
        formatter_class=formatter,
    )
    plot.add_argument("model", metavar="MODEL")
    _add_key_file(plot, "verify MODEL, an export, with the key in this file (HMAC-SHA256)")
    plot.add_argument("--output-dir", required=True, metavar="DIR")
    plot.add_argument(
        "--monitor-dir",
        default=None,
        metavar="DIR",
        help="Monitor logs for the learning curve (default: <model>_monitor if it exists)",
    )
    plot.add_argument(
        "--dims",
        type=_names,
        default=["0", "1"],
        metavar="A,B",
        help="the two inputs on the axes (names or indices)",
    )
    plot.add_argument(
        "--fix",
        type=_assignment,
        action="append",
        default=[],
        metavar="INPUT=VALUE",
        help="value of an input off the axes (default: the middle of its range)",
    )
    plot.add_argument("--input-names", type=_names, default=None, metavar="A,B,...")
    plot.add_argument("--action-names", type=_names, default=None, metavar="A,B,...")

    export = commands.add_parser(
        "export",
        help="write a model as pickle-free JSON + NPZ, or its greedy controller as C, ONNX, FLL or FIS",
        description="Write MODEL as OUT.json (spaces, hyperparameters, checksums) and OUT.npz (arrays). "
        "Load it with HFQL.from_export(OUT) or pass OUT.json as MODEL to the other commands. "
        "When OUT ends in .c (C99, with a .h beside it), .onnx, .fll (fuzzylite) or .fis (MATLAB), "
        "write the greedy controller in that format instead (see docs/guide/deploy.rst).",
        formatter_class=formatter,
    )
    export.add_argument("model", metavar="MODEL")
    export.add_argument("out", metavar="OUT")
    _add_key_file(export, "sign OUT with the key in this file (and verify MODEL if it is an export)")
    export.add_argument(
        "--input-names",
        type=_names,
        default=None,
        metavar="A,B,...",
        help="deploy formats: the inputs' names",
    )
    export.add_argument(
        "--action-names",
        type=_names,
        default=None,
        metavar="A,B,...",
        help="deploy formats: Box action dimensions' names, or Discrete actions' (FLL/FIS q outputs)",
    )

    compile_ = commands.add_parser(
        "compile",
        help="compile the numba kernels into numba's cache now, once per install",
        description="Compile every HFQL kernel now (tiny throw-away models reach each one), so that no "
        "later process spends its first minute compiling: run it once after installing, e.g. in a "
        "container image's build step. numba keeps the cache under NUMBA_CACHE_DIR if set, else beside "
        "the installed sources (or in the user's cache folder when those are read-only).",
        formatter_class=formatter,
    )
    compile_.add_argument(
        "--no-engine",
        action="store_true",
        help="skip the batched engine of benchmarks/paper_table1.py (sb3_hfql.batched)",
    )
    return parser


MAX_KEY_FILE_BYTES = 64 * 1024


def _add_key_file(parser: argparse.ArgumentParser, help_text: str) -> None:
    parser.add_argument(
        "--key-file",
        default=None,
        metavar="FILE",
        help=help_text + "; the key is the file's bytes without surrounding whitespace",
    )


def read_key_file(path: str | None) -> bytes | None:
    """The HMAC key in a file (never taken from the command line, where others could read it)."""
    if path is None:
        return None
    file = Path(path)
    if not file.is_file():
        raise CLIError(f"key file {path} does not exist or is not a file")
    if file.stat().st_size > MAX_KEY_FILE_BYTES:
        raise CLIError(f"key file {path} is larger than {MAX_KEY_FILE_BYTES:,} bytes; is it the right file?")
    key = file.read_bytes().strip()
    if not key:
        raise CLIError(f"key file {path} is empty; write the shared secret into it")
    return key


# -- helpers -------------------------------------------------------------------------------------
def make_env(env_id: str):
    """gym.make with a one-line error (and a suggestion) for unknown ids."""
    import gymnasium as gym

    import sb3_hfql  # noqa: F401  (registers the sb3_hfql/ ids)

    if ":" not in env_id and env_id not in gym.registry:
        close = difflib.get_close_matches(env_id, list(gym.registry), n=1)
        hint = f"; did you mean {close[0]}?" if close else ""
        raise CLIError(f"unknown environment {env_id!r}{hint}")
    try:
        return gym.make(env_id)
    except (gym.error.Error, ImportError, TypeError) as error:
        raise CLIError(f"cannot create environment {env_id!r}: {error}") from None


def load_model(path: str, env=None, key: bytes | None = None, key_required: bool = True):
    """An HFQL model from a .zip (HFQL.save) or an export (.json/.npz, or their common stem);
    with ``key``, an export's signature is verified (and a .zip, which cannot be signed, refused
    unless ``key_required`` is False)."""
    from sb3_hfql import HFQL

    p = Path(path)
    with_suffix = {suffix: p.with_name(p.name + suffix) for suffix in (".zip", ".json")}
    if p.suffix in (".json", ".npz"):
        if not p.with_suffix(".json").is_file():
            raise CLIError(f"no model at {path}: {p.with_suffix('.json').name} is missing")
        return HFQL.from_export(p, env=env, key=key)
    zip_path = p if p.is_file() else with_suffix[".zip"] if with_suffix[".zip"].is_file() else None
    if zip_path is not None:
        if key is not None and key_required:
            raise CLIError(
                f"--key-file verifies exports, but {zip_path} is a .zip, which cannot be signed; "
                f"export it with a key and load the export"
            )
        return HFQL.load(zip_path, env=env)
    if with_suffix[".json"].is_file():
        return HFQL.from_export(p, env=env, key=key)
    raise CLIError(f"no model at {path} (expected a .zip written by 'sb3-hfql train' or an export's .json)")


def check_outputs(files: Sequence[tuple[Path, str]] = (), folders: Sequence[tuple[Path, str]] = ()) -> None:
    """A one-line CLIError, before any work, for an output that cannot be written: below a regular
    file, in a folder this process cannot write, or an existing folder where a file goes."""
    from sb3_hfql.files.atomic import check_output_file, check_output_folder

    try:
        for path, what in files:
            check_output_file(path, what)
        for path, what in folders:
            check_output_folder(path, what)
    except ValueError as error:
        raise CLIError(str(error)) from None


def _safe_name(env_id: str) -> str:
    return env_id.split(":")[-1].replace("/", "-")


def _read_config(path: str, env_id: str) -> dict[str, Any]:
    from sb3_hfql.files.safe_yaml import read_yaml_file

    try:
        data = read_yaml_file(path, what=f"config file {path}") or {}
    except FileNotFoundError as error:
        raise CLIError(str(error)) from None
    if not isinstance(data, dict):
        raise CLIError(f"config file {path} must be a mapping of hyperparameters")
    sections = {k: v for k, v in data.items() if isinstance(v, dict) and k not in ("policy_kwargs",)}
    if sections and (env_id in data or "default" in data or len(sections) == len(data)):
        section = data.get(env_id, data.get("default"))
        if not isinstance(section, dict):
            raise CLIError(f"config file {path} has no section for {env_id!r} (sections: {sorted(sections)})")
        data = dict(section)
    return dict(data)


def _train_kwargs(args: argparse.Namespace) -> tuple[dict[str, Any], int | None, int, Callable | None]:
    from sb3_hfql.config import check_int, check_real, check_seed, hyperparameter_names
    from sb3_hfql.hfql import HFQL
    from sb3_hfql.hyperparams import tuned_hyperparameters
    from sb3_hfql.wrappers import wrapper_from_config

    allowed = set(hyperparameter_names(HFQL)) | {"tensorboard_log", "verbose"}
    config: dict[str, Any] = {}
    if args.tuned:
        try:
            config.update(tuned_hyperparameters(args.env, with_run_keys=True))
        except KeyError as error:
            raise CLIError(str(error.args[0])) from None
    if args.config:
        config.update(_read_config(args.config, args.env))
    for key, value in args.set:
        config[key] = value
    steps = config.pop("n_timesteps", None)
    if steps is not None:
        steps = check_real("n_timesteps", steps, 1.0)
    n_envs = check_int("n_envs", config.pop("n_envs", 1), 1, MAX_N_ENVS, hint="environments, as for --n-envs")
    try:  # applied around each Monitor'd env, as the zoo's make_vec_env(wrapper_class=...)
        wrapper = wrapper_from_config(config.pop("env_wrapper", None))
    except ValueError as error:
        raise CLIError(f"config: {error}") from None
    policy = config.pop("policy", "FuzzyPolicy")
    if policy not in ("FuzzyPolicy", "FuzzyQPolicy"):
        raise CLIError(f"config: policy must be FuzzyPolicy, got {policy!r}")
    for dest in _HYPER_OPTIONS:
        if hasattr(args, dest):  # flags default to SUPPRESS: present only when given
            config[dest] = getattr(args, dest)
    if isinstance(config.get("learning_rate"), str):
        raise CLIError(
            f"learning_rate must be a number, got {config['learning_rate']!r} (zoo schedules are not read here)"
        )
    zoo_only = sorted(set(config) & (ZOO_RUN_KEYS - _RUN_KEYS))
    if zoo_only:
        raise CLIError(
            f"{zoo_only} are RL Zoo settings that `train` does not apply; use sb3-hfql-zoo for them"
        )
    unknown = sorted(set(config) - allowed - _RUN_KEYS)
    if unknown:
        raise CLIError(f"unknown hyperparameter(s) {unknown}; HFQL takes {sorted(allowed)}")
    if isinstance(config.get("grid"), list):
        config["grid"] = tuple(config["grid"])
    if args.seed is not None:
        config["seed"] = args.seed
    config["seed"] = check_seed(config.get("seed"))  # before make_vec_env seeds the envs with it
    if args.n_envs is not None:
        n_envs = args.n_envs
    if args.steps is not None:
        steps = args.steps
    return config, None if steps is None else int(float(steps)), n_envs, wrapper


# -- commands --------------------------------------------------------------------------------------
def _hint_tuned_section(args: argparse.Namespace) -> None:
    """One line on stderr, after a run, when ENV has a shipped section that the run did not start
    from (no --tuned, --config or --rules-spec): HFQL's defaults are not tuned for it."""
    from sb3_hfql.hyperparams import tuned_env_ids

    if args.tuned or args.config or args.rules_spec or args.env not in tuned_env_ids():
        return
    print(
        f"sb3-hfql: training {args.env} with HFQL's defaults; it has tuned settings in "
        "sb3_hfql/hyperparams/hfql.yml: pass --tuned to start from them",
        file=sys.stderr,
    )


def cmd_train(args: argparse.Namespace) -> int:
    from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback
    from stable_baselines3.common.env_util import make_vec_env

    from sb3_hfql import HFQL

    kwargs, steps, n_envs, wrapper = _train_kwargs(args)
    steps = steps or 100_000
    _check_settings(args.env, args.rules_spec, kwargs, wrapper)
    output = Path(args.output or f"hfql_{_safe_name(args.env)}")
    if output.suffix == ".zip":
        output = output.with_suffix("")
    monitor_dir = Path(args.monitor_dir) if args.monitor_dir else output.with_name(output.name + "_monitor")
    checkpoints = output.with_name(output.name + "_checkpoints")
    folders = [(monitor_dir, "--monitor-dir")]
    if args.checkpoint_freq:
        folders.append((checkpoints, "the checkpoint folder"))
    if args.tensorboard_log:
        folders.append((Path(args.tensorboard_log), "--tensorboard-log"))
    check_outputs(files=[(output.with_name(output.name + ".zip"), "--output")], folders=folders)
    monitor_dir.mkdir(parents=True, exist_ok=True)
    env = make_vec_env(
        make_env_fn(args.env),
        n_envs=n_envs,
        seed=kwargs.get("seed"),
        monitor_dir=str(monitor_dir),
        wrapper_class=wrapper,
    )
    kwargs.setdefault("verbose", args.verbose)
    if args.tensorboard_log:
        kwargs["tensorboard_log"] = args.tensorboard_log
    if args.rules_spec:
        model = HFQL.from_rules(env, args.rules_spec, **kwargs)
    else:
        model = HFQL("FuzzyPolicy", env, **kwargs)
    callbacks: list[BaseCallback] = []
    if args.checkpoint_freq:
        callbacks.append(
            CheckpointCallback(
                save_freq=max(args.checkpoint_freq // n_envs, 1),
                save_path=str(checkpoints),
                name_prefix=output.name,
            )
        )
    interrupted = False
    try:
        model.learn(steps, callback=callbacks or None, progress_bar=args.progress_bar)
    except KeyboardInterrupt:
        interrupted = True
    except OSError as error:  # a checkpoint that could not be written (a full disk): keep the model
        _save_or_rescue(model, output)
        raise CLIError(
            f"training stopped after {model.num_timesteps:,} steps: {error}; the model so far was saved "
            f"to {output}.zip"
        ) from None
    _save_or_rescue(model, output)
    rewards = [info["r"] for info in model.ep_info_buffer or []]
    summary = (
        f"mean episode reward of the last {len(rewards)}: {sum(rewards) / len(rewards):.2f}"
        if rewards
        else "no episode finished"
    )
    print(
        f"{'interrupted; ' if interrupted else ''}saved {output}.zip after {model.num_timesteps:,} steps: "
        f"{model.n_rules} rules, {summary}; Monitor logs in {monitor_dir}"
    )
    _hint_tuned_section(args)  # after the run, so that an error stays one line
    return 130 if interrupted else 0


def _save_or_rescue(model: Any, output: Path) -> None:
    """Save the trained model to ``output``; if that fails (a full disk, a folder gone), save it
    to a fallback file instead and raise a CLIError that names both, so the run is not lost."""
    import tempfile
    import time

    try:
        output.parent.mkdir(parents=True, exist_ok=True)
        model.save(output)
        return
    except OSError as error:
        failure = f"could not save {output}.zip ({error.strerror or error})"
    name = f"{output.name}-rescued-{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}.zip"
    for folder in (Path(tempfile.gettempdir()), Path.home(), Path.cwd()):
        fallback = folder / name
        try:
            model.save(fallback)
        except OSError:
            continue
        raise CLIError(
            f"{failure}; the trained model was saved to {fallback} instead: move it where it belongs"
        )
    raise CLIError(
        f"{failure}, nor to {name} in the temporary folder, the home folder or here; the run is lost"
    )


def _check_settings(
    env_id: str, rules_spec: str | None, kwargs: dict[str, Any], wrapper: Callable | None = None
) -> None:
    """Check the settings on a plain (wrapped) env, so that an unknown id, a bad hyperparameter or
    rule spec is a one-line error before any file or folder is written. Without a rule spec no
    model is built: the constructor's checks run without ``_setup_model`` (no bounds warm-up, no
    arrays), then the rule base's layout and memory cap are checked from the spaces."""
    from sb3_hfql import HFQL
    from sb3_hfql.policies import checked_layout, rule_base_bounds
    from sb3_hfql.spaces import leaves_inputs_unbounded

    env = make_env(env_id)
    if wrapper is not None:
        env = wrapper(env)
    try:
        settings = {**kwargs, "verbose": 0}
        if rules_spec:  # the spec is resolved against a built rule base
            HFQL.from_rules(env, rules_spec, **settings)
        else:
            model = HFQL("FuzzyPolicy", env, _init_setup_model=False, **settings)
            rule_base = model.rule_base_config
            measured = leaves_inputs_unbounded(rule_base.observation_bounds)  # at construction
            if (rule_base.observation_bounds is not None or rule_base.angle_pairs) and not measured:
                rule_base_bounds(env.observation_space, rule_base)  # as the policy will
            checked_layout(model._n_inputs() or 0, env.action_space, rule_base)
    finally:
        env.close()


def make_env_fn(env_id: str):
    def factory():
        return make_env(env_id)

    return factory


def _check_spaces(model, env, model_path: str, env_id: str) -> None:
    from sb3_hfql.files.export import spaces_equal

    if not spaces_equal(model.observation_space, env.observation_space) or not spaces_equal(
        model.action_space, env.action_space
    ):
        raise CLIError(
            f"{model_path} was trained on observation {model.observation_space} / action {model.action_space}, "
            f"but {env_id} has {env.observation_space} / {env.action_space} (trained with `train --tuned` "
            f"and an env_wrapper? pass --tuned here too)"
        )


def cmd_evaluate(args: argparse.Namespace) -> int:
    import numpy as np

    env = make_env(args.env)
    if args.tuned:
        from sb3_hfql.hyperparams import tuned_hyperparameters
        from sb3_hfql.wrappers import wrapper_from_config

        try:
            wrapper = wrapper_from_config(
                tuned_hyperparameters(args.env, with_run_keys=True).get("env_wrapper")
            )
        except KeyError as error:
            raise CLIError(str(error.args[0])) from None
        if wrapper is not None:
            env = wrapper(env)
    model = load_model(args.model, key=read_key_file(args.key_file))
    _check_spaces(model, env, args.model, args.env)
    returns, lengths, successes = [], [], []
    obs, _ = env.reset(seed=args.seed)
    for _ in range(args.episodes):
        total, length, done = 0.0, 0, False
        terminated = truncated = False
        info: dict = {}
        while not done:
            action, _ = model.predict(obs, deterministic=not args.stochastic)
            if model.policy.discrete:
                action = int(action)
            obs, reward, terminated, truncated, info = env.step(action)
            total += float(reward)
            length += 1
            done = terminated or truncated
        returns.append(total)
        lengths.append(length)
        successes.append(
            bool(info["is_success"]) if "is_success" in info else bool(terminated and not truncated)
        )
        obs, _ = env.reset()
    env.close()
    mode = "stochastic" if args.stochastic else "greedy"
    source = "info['is_success']" if "is_success" in info else "terminated before the time limit"
    print(f"{args.model} on {args.env}: {args.episodes} episodes ({mode})")
    print(f"  mean reward   {np.mean(returns):.2f} +/- {np.std(returns):.2f} (std)")
    print(f"  mean length   {np.mean(lengths):.1f}")
    print(f"  success rate  {100.0 * np.mean(successes):.1f} % ({source})")
    return 0


def cmd_rules(args: argparse.Namespace) -> int:
    model = load_model(args.model, key=read_key_file(args.key_file))
    rules = model.rules(
        input_names=args.input_names,
        action_names=args.action_names,
        sort_by=args.sort_by,
        min_visits=args.min_visits,
        top=args.top,
        label_style="numeric" if args.numeric else "words",
    )
    print(rules.to_markdown() if args.markdown else rules.to_text())
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    try:
        from sb3_hfql.plotting import plot_all
    except ImportError as error:  # pragma: no cover - matplotlib missing
        raise CLIError(str(error)) from None
    check_outputs(folders=[(Path(args.output_dir), "--output-dir")])
    model = load_model(args.model, key=read_key_file(args.key_file))
    dims = [int(d) if d.isdigit() else d for d in args.dims]
    fixed = {(int(k) if k.isdigit() else k): float(v) for k, v in args.fix}
    monitor = args.monitor_dir
    if monitor is None:
        stem = Path(args.model)
        stem = stem.with_suffix("") if stem.suffix in (".zip", ".json", ".npz") else stem
        default = stem.with_name(stem.name + "_monitor")
        monitor = str(default) if any(default.glob("*monitor.csv")) else None
    elif not Path(monitor).is_dir():
        raise CLIError(f"no Monitor log directory {monitor}")
    paths = plot_all(model, args.output_dir, monitor, dims, fixed, args.input_names, args.action_names)
    for name, path in paths.items():
        print(f"{name:15s} {path}")
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    from sb3_hfql.deploy import deploy_format, export_deployed
    from sb3_hfql.files.export import export_paths

    suffix = deploy_format(args.out)
    if suffix is not None:  # the deploy formats are not signed; a key still verifies MODEL
        out = Path(args.out)
        check_outputs(
            files=[(out, "OUT")] + ([(out.with_suffix(".h"), "OUT's header")] if suffix == ".c" else [])
        )
        model = load_model(args.model, key=read_key_file(args.key_file), key_required=False)
        names = {"input_names": args.input_names, "action_names": args.action_names}
        written = export_deployed(model, args.out, **names)
        print(f"wrote {' and '.join(map(str, written))} ({model.n_rules} rules, greedy controller)")
        return 0
    if args.input_names is not None or args.action_names is not None:
        raise CLIError(
            "--input-names and --action-names name a deploy format's variables (OUT ending in .c, "
            ".onnx, .fll or .fis); a JSON + NPZ export keeps the model itself"
        )
    check_outputs(files=[(path, "OUT") for path in export_paths(args.out)])
    key = read_key_file(args.key_file)
    model = load_model(args.model, key=key, key_required=False)
    json_path, npz_path = model.export(args.out, key=key)
    print(f"wrote {json_path} and {npz_path} ({model.n_rules} rules)")
    return 0


def cmd_compile(args: argparse.Namespace) -> int:
    from sb3_hfql.precompile import precompile

    done = precompile(engine=not args.no_engine)
    compiled = int(done["kernels compiled"])
    what = f"compiled {compiled} kernels" if compiled else "nothing to compile: every kernel was in the cache"
    print(f"{what} ({done['seconds']:.1f} s, {done['cpu seconds']:.1f} s of CPU)")
    return 0


COMMANDS = {
    "train": cmd_train,
    "evaluate": cmd_evaluate,
    "rules": cmd_rules,
    "plot": cmd_plot,
    "export": cmd_export,
    "compile": cmd_compile,
}


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        args = build_parser().parse_args(argv)
        return COMMANDS[args.command](args)
    except SystemExit as exit_:  # --help, --version
        return int(exit_.code or 0) if not isinstance(exit_.code, str) else 2
    except BrokenPipeError:  # `sb3-hfql rules ... | head`: the reader left; say nothing more
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141
    except (CLIError, ValueError, ImportError, OverflowError, OSError, MemoryError) as error:
        # OSError: FileNotFoundError, PermissionError, a full disk (ENOSPC), ...
        message = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        if isinstance(error, OverflowError):
            message = f"a number is too large ({message}); give a smaller value"
        elif isinstance(error, MemoryError):
            message = "out of memory; choose smaller settings (grid, max_rules, n_envs)"
        prefix = "" if message.startswith(PROG) else f"{PROG}: error: "
        print(f"{prefix}{message}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
