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


class AngleObservation(gym.ObservationWrapper):
    """Replace (cos, sin) pairs of a 1-D Box observation by their angle ``atan2(sin, cos)``.

    The angle takes the place of the pair's cosine; the other inputs keep their order and bounds.

    :param env: an env with a 1-D Box observation space
    :param pairs: (cos index, sin index) of each angle; None: every pair of adjacent inputs that the
        space bounds to [-1, 1], in order (Pendulum-v1: (0, 1); Acrobot-v1: (0, 1) and (2, 3))
    """

    def __init__(self, env: gym.Env, pairs: Sequence[Sequence[int]] | None = None):
        super().__init__(env)
        space = env.observation_space
        if not (isinstance(space, spaces.Box) and len(space.shape) == 1):
            raise ValueError(f"AngleObservation needs a 1-D Box observation space, got {space}")
        n = space.shape[0]
        chosen = self._unit_pairs(space) if pairs is None else [tuple(int(i) for i in pair) for pair in pairs]
        used = [i for pair in chosen for i in pair]
        if (
            any(len(pair) != 2 for pair in chosen)
            or len(set(used)) != len(used)
            or not all(0 <= i < n for i in used)
        ):
            raise ValueError(
                f"pairs must list distinct (cos index, sin index) pairs of inputs 0..{n - 1}, got {pairs!r}"
            )
        if not chosen:
            raise ValueError(
                f"no (cos, sin) pair of inputs bounded to [-1, 1] in {space}; pass pairs=[(cos, sin)]"
            )
        self.pairs = chosen
        sines = {sin for _, sin in chosen}
        self._keep = [i for i in range(n) if i not in sines]  # each cosine's slot takes the angle
        self._cos_at = {cos: sin for cos, sin in chosen}
        low = np.array([-np.pi if i in self._cos_at else space.low[i] for i in self._keep], dtype=np.float32)
        high = np.array([np.pi if i in self._cos_at else space.high[i] for i in self._keep], dtype=np.float32)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)

    @staticmethod
    def _unit_pairs(space: spaces.Box) -> list[tuple[int, int]]:
        unit = [bool(space.low[i] == -1.0 and space.high[i] == 1.0) for i in range(space.shape[0])]
        pairs, i = [], 0
        while i + 1 < len(unit):
            if unit[i] and unit[i + 1]:
                pairs.append((i, i + 1))
                i += 2
            else:
                i += 1
        return pairs

    def observation(self, observation: Any) -> np.ndarray:
        obs = np.asarray(observation, dtype=np.float64)
        out = [np.arctan2(obs[self._cos_at[i]], obs[i]) if i in self._cos_at else obs[i] for i in self._keep]
        return np.asarray(out, dtype=np.float32)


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
