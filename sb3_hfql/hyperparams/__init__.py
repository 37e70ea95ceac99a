"""The tuned HFQL settings per environment, shipped inside the package.

``hfql.yml`` beside this module is the single source of every tuned value: ``sb3-hfql train
ENV --tuned``, ``sb3-hfql-zoo`` (RL Baselines3 Zoo's format: one section per env id) and the
benchmark scripts all read it. :func:`tuned_hyperparameters` returns one env's section.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from sb3_hfql.config import ZOO_RUN_KEYS

HYPERPARAMS_FILE = Path(__file__).with_name("hfql.yml")
"""The packaged hyperparameter file (RL Baselines3 Zoo format)."""

ZOO_KEYS = ZOO_RUN_KEYS
"""Keys of a zoo section that describe the run rather than HFQL's constructor arguments."""


def load_hyperparameter_file(path: str | Path = HYPERPARAMS_FILE) -> dict[str, dict[str, Any]]:
    """Every section of a zoo-format YAML file, read with :func:`sb3_hfql.files.safe_yaml.read_yaml_file`."""
    from sb3_hfql.files.safe_yaml import read_yaml_file

    file = Path(path)
    data = read_yaml_file(file)
    if not isinstance(data, dict) or not all(isinstance(v, dict) for v in data.values()):
        raise ValueError(f"{file} must map env ids to sections of hyperparameters")
    return data


def tuned_env_ids() -> list[str]:
    """The env ids with a tuned section in the packaged file."""
    return [key for key in load_hyperparameter_file() if key != "default"]


def tuned_hyperparameters(env_id: str, with_run_keys: bool = False) -> dict[str, Any]:
    """The packaged section for ``env_id``: HFQL constructor arguments (and, with
    ``with_run_keys``, the zoo's ``n_timesteps``/``policy``/... as well).

    :raises KeyError: with the ids that do have a section, when ``env_id`` has none
    """
    sections = load_hyperparameter_file()
    if env_id not in sections or env_id == "default":
        known = ", ".join(tuned_env_ids())
        raise KeyError(f"no tuned HFQL settings for {env_id!r} in {HYPERPARAMS_FILE.name}; tuned: {known}")
    section = dict(sections[env_id])
    if not with_run_keys:
        section = {key: value for key, value in section.items() if key not in ZOO_KEYS}
    return section


__all__ = [
    "HYPERPARAMS_FILE",
    "ZOO_KEYS",
    "load_hyperparameter_file",
    "tuned_env_ids",
    "tuned_hyperparameters",
]
