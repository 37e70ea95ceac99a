"""Angles given as (cos, sin) pairs, read as one input each: the one implementation that
:class:`~sb3_hfql.wrappers.AngleObservation` and HFQL's ``angle_inputs`` share.

A rule base partitions each input separately. An angle given as its cosine and sine (Pendulum,
Acrobot) spends rules on the impossible combinations of the pair and splits the circle unevenly;
read as ``atan2(sin, cos)`` in [-pi, pi] it is one input that a grid covers evenly. The angle takes
the place of the pair's cosine; the sine's input is dropped; the other inputs keep their order.
The choice is ours, not the paper's (its mountain car has no angle).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces

from sb3_hfql.config import AnglePairs as Pairs
from sb3_hfql.config import check_angle_inputs, check_pairs

ANGLE_BOUND = float(np.float32(np.pi))  # 3.1415927410125732: pi rounded up to float32


def unit_pairs(space: spaces.Space) -> Pairs:
    """Every pair of adjacent inputs, in order, that a 1-D Box bounds to exactly [-1, 1] (Pendulum-v1:
    (0, 1); Acrobot-v1: (0, 1) and (2, 3)); () for any other space."""
    if not (isinstance(space, spaces.Box) and len(space.shape) == 1):
        return ()
    unit = [bool(space.low[i] == -1.0 and space.high[i] == 1.0) for i in range(space.shape[0])]
    pairs, i = [], 0
    while i + 1 < len(unit):
        if unit[i] and unit[i + 1]:
            pairs.append((i, i + 1))
            i += 2
        else:
            i += 1
    return tuple(pairs)


def resolve_pairs(value: Any, space: spaces.Space, what: str = "angle_inputs") -> Pairs:
    """The pairs ``value`` names for an observation ``space``: () for None, :func:`unit_pairs` for
    ``"auto"`` (a ValueError when it finds none), explicit pairs checked against a 1-D Box."""
    value = check_angle_inputs(value, what)
    if value is None:
        return ()
    if not (isinstance(space, spaces.Box) and len(space.shape) == 1):
        raise ValueError(
            f"{what} applies to a 1-D Box observation space of (cos, sin) pairs, not to {space}; drop {what}"
        )
    if isinstance(value, str):
        pairs = unit_pairs(space)
        if not pairs:
            raise ValueError(
                f"{what}='auto' found no pair of adjacent inputs bounded to [-1, 1] in {space}; "
                f"name the pairs, {what}=[(cos index, sin index)], or drop {what}"
            )
        return pairs
    return check_pairs(value, space.shape[0], what)


def kept_inputs(n_inputs: int, pairs: Pairs) -> list[int]:
    """The observation inputs that stay (in order): all but each pair's sine."""
    sines = {sin for _, sin in pairs}
    return [i for i in range(n_inputs) if i not in sines]


def angle_bounds(low: np.ndarray, high: np.ndarray, pairs: Pairs) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of the inputs after :func:`to_angles`: [-pi, pi] in each cosine's place (pi as float32
    holds it, ``ANGLE_BOUND``, as in AngleObservation's space)."""
    cosines = {cos for cos, _ in pairs}
    keep = kept_inputs(low.shape[0], pairs)
    new_low = np.array([-ANGLE_BOUND if i in cosines else low[i] for i in keep], dtype=low.dtype)
    new_high = np.array([ANGLE_BOUND if i in cosines else high[i] for i in keep], dtype=high.dtype)
    return new_low, new_high


def to_angles(rows: np.ndarray, pairs: Pairs) -> np.ndarray:
    """(n, inputs) observation rows with each (cos, sin) pair replaced by ``atan2(sin, cos)`` in the
    cosine's column (float64, contiguous); the rows themselves when there are no pairs.

    The angle is rounded to float32, the dtype of :class:`~sb3_hfql.wrappers.AngleObservation`'s
    space, so that ``HFQL(env, angle_inputs=...)`` and ``HFQL(AngleObservation(env))`` see the same
    numbers and learn the same rule base bit for bit (float32 holds an angle to about 1e-7 rad)."""
    if not pairs:
        return rows
    out = np.array(rows, dtype=np.float64)
    for cos, sin in pairs:
        angle = np.arctan2(np.asarray(rows[:, sin], np.float64), np.asarray(rows[:, cos], np.float64))
        out[:, cos] = angle.astype(np.float32)
    return np.ascontiguousarray(out[:, kept_inputs(rows.shape[1], pairs)])


def input_names(n_inputs: int, pairs: Pairs) -> tuple[str, ...]:
    """Default names of the inputs after :func:`to_angles`, by observation index: ``x2`` for an input
    read as it is, ``atan2_x1_x0`` for the angle of the pair (0, 1) (what a deployed controller is fed)."""
    sine_of = dict(pairs)
    return tuple(
        f"atan2_x{sine_of[i]}_x{i}" if i in sine_of else f"x{i}" for i in kept_inputs(n_inputs, pairs)
    )


def as_list(pairs: Sequence[Sequence[int]]) -> list[list[int]]:
    """Pairs as plain lists (a JSON or YAML value)."""
    return [[int(cos), int(sin)] for cos, sin in pairs]


__all__ = [
    "Pairs",
    "angle_bounds",
    "as_list",
    "check_pairs",
    "input_names",
    "kept_inputs",
    "resolve_pairs",
    "to_angles",
    "unit_pairs",
]
