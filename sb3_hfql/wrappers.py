"""Gymnasium wrappers that give a fuzzy rule base inputs it can partition well.

A rule base partitions each input separately. An angle given as its cosine and sine (Pendulum,
Acrobot) spends rules on the impossible combinations of the pair and splits the circle unevenly;
:class:`AngleObservation` replaces each (cos, sin) pair with the angle itself, in [-pi, pi]. The
tuned settings of ``sb3_hfql/hyperparams/hfql.yml`` name it through the RL Zoo's ``env_wrapper``
key where they use it (the choice is ours, not the paper's; the SB3 baselines see the raw inputs).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sb3_hfql import angles


class AngleObservation(gym.ObservationWrapper):
    """Replace (cos, sin) pairs of a 1-D Box observation by their angle ``atan2(sin, cos)``.

    The angle takes the place of the pair's cosine; the other inputs keep their order and bounds.
    ``HFQL(env, angle_inputs=...)`` does the same inside the model (:mod:`sb3_hfql.angles`, one
    implementation), so that the model takes the env's own observations.

    :param env: an env with a 1-D Box observation space
    :param pairs: (cos index, sin index) of each angle; None: every pair of adjacent inputs that the
        space bounds to [-1, 1], in order (Pendulum-v1: (0, 1); Acrobot-v1: (0, 1) and (2, 3))
    """

    def __init__(self, env: gym.Env, pairs: Sequence[Sequence[int]] | None = None):
        super().__init__(env)
        space = env.observation_space
        if not (isinstance(space, spaces.Box) and len(space.shape) == 1):
            raise ValueError(f"AngleObservation needs a 1-D Box observation space, got {space}")
        if pairs is None:
            chosen = angles.unit_pairs(space)
            if not chosen:
                raise ValueError(
                    f"no (cos, sin) pair of inputs bounded to [-1, 1] in {space}; pass pairs=[(cos, sin)]"
                )
        else:
            chosen = angles.check_pairs(pairs, space.shape[0], "pairs")
        self.pairs = list(chosen)
        low, high = angles.angle_bounds(
            np.asarray(space.low, dtype=np.float32), np.asarray(space.high, dtype=np.float32), chosen
        )
        self.observation_space = spaces.Box(low, high, dtype=np.float32)

    def observation(self, observation: Any) -> np.ndarray:
        rows = np.asarray(observation, dtype=np.float64).reshape(1, -1)
        return angles.to_angles(rows, tuple(self.pairs))[0].astype(np.float32)  # the space's dtype


# The modules a config file's env_wrapper may name: this package's wrappers and Gymnasium's own
# (importing any other module would run code the file chose).
IMPORTABLE_WRAPPER_MODULES = ("sb3_hfql.wrappers", "gymnasium.wrappers")


def names_only_own_wrappers(value: Any) -> bool:
    """Whether an ``env_wrapper`` value names only sb3_hfql's own wrappers (with data arguments)."""
    own = {f"sb3_hfql.wrappers.{name}" for name in WRAPPERS}
    for item in value if isinstance(value, list) else [value]:
        if isinstance(item, dict) and len(item) == 1:
            name, kwargs = next(iter(item.items()))
            if not isinstance(kwargs, dict):
                return False
            item = name
        if item not in own:
            return False
    return True


def wrapper_from_config(spec: Any) -> Callable[[gym.Env], gym.Env] | None:
    """The env wrapper an RL Zoo section's ``env_wrapper`` names, as the zoo's ``get_wrapper_class``
    reads it: ``"module.Class"``, ``{"module.Class": {kwargs}}``, or a list of these (applied in
    order); None for None. Each name must be a ``gymnasium.Wrapper`` subclass (a ValueError names
    the entry otherwise), so a config file cannot name an arbitrary function to call."""
    if spec is None:
        return None
    wrappers: list[tuple[type, dict]] = []
    for entry in spec if isinstance(spec, list) else [spec]:
        kwargs: Any = {}
        if isinstance(entry, dict) and len(entry) == 1:
            entry, kwargs = next(iter(entry.items()))
        if not isinstance(entry, str) or "." not in entry or not isinstance(kwargs, dict):
            raise ValueError(
                f"env_wrapper entries must be 'module.Class' or {{'module.Class': {{keyword: value}}}}, "
                f"got {entry!r}"
            )
        module, _, name = entry.rpartition(".")
        if module not in IMPORTABLE_WRAPPER_MODULES:
            raise ValueError(
                f"env_wrapper {entry!r} names a module a config file may not import (importing runs "
                f"its code); use a wrapper of {' or '.join(IMPORTABLE_WRAPPER_MODULES)}, or wrap the env "
                f"in your own script"
            )
        try:
            cls = getattr(importlib.import_module(module), name)
        except (ImportError, AttributeError) as error:
            raise ValueError(f"env_wrapper {entry!r} could not be imported: {error}") from None
        if not (isinstance(cls, type) and issubclass(cls, gym.Wrapper)):
            raise ValueError(f"env_wrapper {entry!r} is not a gymnasium.Wrapper subclass")
        wrappers.append((cls, dict(kwargs)))

    def wrap(env: gym.Env) -> gym.Env:
        for cls, kwargs in wrappers:
            env = cls(env, **kwargs)
        return env

    return wrap


WRAPPERS = ("AngleObservation",)  # the gymnasium.Wrapper subclasses defined here

__all__ = [
    "IMPORTABLE_WRAPPER_MODULES",
    "WRAPPERS",
    *WRAPPERS,
    "names_only_own_wrappers",
    "wrapper_from_config",
]
