"""Angles given as (cos, sin) pairs, read as one input each: the one implementation that
:class:`~sb3_hfql.wrappers.AngleObservation` and HFQL's ``angle_inputs`` share.

A rule base partitions each input separately. An angle given as its cosine and sine (Pendulum,
Acrobot) spends rules on the impossible combinations of the pair and splits the circle unevenly;
read as ``atan2(sin, cos)`` in [-pi, pi] it is one input that a grid covers evenly. The angle takes
the place of the pair's cosine; the sine's input is dropped; the other inputs keep their order.
The choice is ours, not the paper's (its mountain car has no angle).

Which pairs: ``angle_inputs="detect"`` (HFQL's default) takes the pairs of adjacent inputs a Box
bounds to [-1, 1] (:func:`unit_pairs`) that the env's reset and a short random rollout show on the
unit circle with an angle that moves (:func:`detect_pairs`): there the angle holds everything the
pair does. ``"auto"`` takes every such pair without looking; explicit pairs are taken as given.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv

from sb3_hfql.config import DETECT_ANGLES, check_angle_inputs, check_pairs
from sb3_hfql.config import AnglePairs as Pairs
from sb3_hfql.spaces import check_action_space, random_observations

ANGLE_BOUND = float(np.float32(np.pi))  # 3.1415927410125732: pi rounded up to float32
# angle_inputs="detect" (the default; ours): a candidate pair (unit_pairs) is read as an angle only
# if every observation of the reset and DETECT_STEPS random steps has cos^2 + sin^2 within
# CIRCLE_TOLERANCE of 1 (float32 rounding is about 1e-7) and its angle takes at least two values
# MIN_ANGLE_SPREAD apart: then atan2(sin, cos) keeps everything the pair holds.
DETECT_STEPS = 32
CIRCLE_TOLERANCE = 1e-4
MIN_ANGLE_SPREAD = 1e-6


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


def off_circle(rows: np.ndarray, pairs: Pairs) -> float:
    """The largest ``|cos^2 + sin^2 - 1|`` of ``pairs`` over (n, inputs) observation ``rows``
    (infinite for a non-finite entry; 0.0 without pairs or rows)."""
    if not pairs or rows.shape[0] == 0:
        return 0.0
    cos, sin = [c for c, _ in pairs], [s for _, s in pairs]
    radius = np.asarray(rows[:, cos], np.float64) ** 2 + np.asarray(rows[:, sin], np.float64) ** 2
    deviation = np.abs(radius - 1.0)
    return float(np.max(np.where(np.isfinite(deviation), deviation, np.inf)))


def circle_pairs(rows: np.ndarray, candidates: Pairs) -> Pairs:
    """The ``candidates`` whose values in (n, inputs) observation ``rows`` all lie on the unit circle
    (within ``CIRCLE_TOLERANCE``) with angles at least ``MIN_ANGLE_SPREAD`` apart: pairs that one
    angle each holds without loss."""
    kept = []
    for pair in candidates:
        if off_circle(rows, (pair,)) > CIRCLE_TOLERANCE:
            continue
        angles = np.arctan2(rows[:, pair[1]], rows[:, pair[0]])
        if np.ptp(angles) >= MIN_ANGLE_SPREAD:
            kept.append(pair)
    return tuple(kept)


def detect_pairs(space: spaces.Space, env: VecEnv | None) -> Pairs:
    """``angle_inputs="detect"``: the pairs :func:`unit_pairs` finds in ``space`` that ``env``'s reset
    and ``DETECT_STEPS`` random steps show on the unit circle (:func:`circle_pairs`). Without a
    candidate pair, or without an env, () and the env is not touched; otherwise the rollout draws
    from the env and its action space (reseed afterwards)."""
    candidates = unit_pairs(space)
    if not candidates or env is None:
        return ()
    check_action_space(env.action_space)  # the rollout samples it: a space HFQL refuses is refused first
    return circle_pairs(random_observations(env, DETECT_STEPS), candidates)


def resolve_pairs(value: Any, space: spaces.Space, what: str = "angle_inputs") -> Pairs:
    """The pairs ``value`` names for an observation ``space``: () for None (and for ``"detect"``,
    whose pairs :func:`detect_pairs` finds from an env), :func:`unit_pairs` for ``"auto"`` (a
    ValueError when it finds none), explicit pairs checked against a 1-D Box."""
    value = check_angle_inputs(value, what)
    if value is None or value == DETECT_ANGLES:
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
    "CIRCLE_TOLERANCE",
    "DETECT_STEPS",
    "MIN_ANGLE_SPREAD",
    "Pairs",
    "angle_bounds",
    "as_list",
    "check_pairs",
    "circle_pairs",
    "detect_pairs",
    "input_names",
    "kept_inputs",
    "off_circle",
    "resolve_pairs",
    "to_angles",
    "unit_pairs",
]
