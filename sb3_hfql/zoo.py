"""Train HFQL with RL Baselines3 Zoo: ``python -m sb3_hfql.zoo --env MountainCar-v0``.

The zoo picks algorithms from ``rl_zoo3.utils.ALGOS`` and reads hyperparameters from
``hyperparams/<algo>.yml`` inside its own package. This entry point adds ``"hfql": HFQL`` to
that table, defaults ``--algo`` to ``hfql`` and, unless ``--conf-file`` is given, points the
zoo at this project's ``hyperparams/hfql.yml``; every other flag is the zoo's own
(``python -m sb3_hfql.zoo --help``), e.g.::

    python -m sb3_hfql.zoo --env sb3_hfql/PaperMountainCar-v0 -n 200000 --seed 0 -f logs/
    python -m sb3_hfql.zoo --env MountainCar-v0 -params learning_rate:0.05 trace_lambda:0.8

The model is written where the zoo writes it: ``<log-folder>/hfql/<env>_<run>/<env>.zip``
(a "/" in the env id becomes "-"); load it with ``HFQL.load``. Requires ``pip install rl_zoo3``.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

ALGO = "hfql"


def default_config() -> Path | None:
    """This project's ``hyperparams/hfql.yml`` (beside the package in a source checkout), if present."""
    candidate = Path(__file__).resolve().parent.parent / "hyperparams" / "hfql.yml"
    return candidate if candidate.is_file() else None


def register() -> None:
    """Add ``"hfql": HFQL`` to the zoo's ALGOS table (the dict train() and ExperimentManager share)."""
    try:
        from rl_zoo3 import utils
    except ImportError as error:  # pragma: no cover - depends on the install
        raise ImportError("the zoo entry point needs RL Baselines3 Zoo: pip install rl_zoo3") from error

    import sb3_hfql  # noqa: F401  (registers the sb3_hfql/ env ids)
    from sb3_hfql import HFQL

    utils.ALGOS[ALGO] = HFQL


def zoo_argv(argv: Sequence[str]) -> list[str]:
    """The zoo's argv with ``--algo hfql`` and our ``--conf-file`` added when not given."""
    args = list(argv)
    flags = {a.split("=", 1)[0] for a in args}
    if "--algo" not in flags:
        args = ["--algo", ALGO, *args]
    algo = args[args.index("--algo") + 1] if "--algo" in args else ALGO
    if algo == ALGO and not flags & {"--conf-file", "-conf"}:
        config = default_config()
        if config is None:
            raise FileNotFoundError(
                "hyperparams/hfql.yml was not found beside the sb3_hfql package; pass --conf-file PATH/hfql.yml"
            )
        args += ["--conf-file", str(config)]
    return args


def main(argv: Sequence[str] | None = None) -> None:
    """Run the zoo's ``train()`` with HFQL available as ``--algo hfql``."""
    register()
    from rl_zoo3.train import train

    args = zoo_argv(sys.argv[1:] if argv is None else argv)
    saved = sys.argv
    sys.argv = [f"{Path(saved[0]).name if saved else 'sb3-hfql-zoo'}", *args]
    try:
        train()
    finally:
        sys.argv = saved


if __name__ == "__main__":  # pragma: no cover
    main()
