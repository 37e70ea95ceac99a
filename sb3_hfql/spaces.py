"""What observation and action spaces mean for a rule base.

Which spaces HFQL accepts (with errors that say how to fix the rest), and the box a rule base
partitions when the observation space does not give a usable one:
``observation_bounds="auto"`` (and the default, for inputs the space leaves unbounded) measures
each input's range from a short warm-up rollout of random actions, widened by a margin; when
the env is a :class:`~stable_baselines3.common.vec_env.VecNormalize` that normalises
observations, ``"auto"`` takes ``[-clip_obs, clip_obs]`` instead (the space keeps the raw
bounds, but the observations HFQL sees are normalised and clipped there).

These choices are ours, not the paper's (its mountain car has fixed bounds).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv, unwrap_vec_normalize

# Sane magnitudes (issue 20): beyond these, the kernels' arithmetic leaves the floats.
# Box action bounds: candidates come from linspace(low, high), whose high - low must be finite;
# 1e15 keeps every bound, and steps between them, exact to well below one unit.
MAX_ACTION_BOUND = 1e15
# Discrete actions are float64 candidates start .. start + n - 1: exact only below 2**53.
MAX_DISCRETE_END = 2**53
# Observation widths: the lattice scale lattice_high / width must stay a finite normal float.
MIN_OBSERVATION_WIDTH = 1e-100


def observation_bounds_of(
    observation_space: spaces.Space, observation_bounds: tuple | None
) -> tuple[np.ndarray, np.ndarray]:
    """The box a rule base partitions: the space's bounds, or the user's where given."""
    if not isinstance(observation_space, spaces.Box) or len(observation_space.shape) != 1:
        raise ValueError(
            f"HFQL needs a 1-D Box observation space (a small vector of continuous inputs), got "
            f"{observation_space}. Flatten Dict/Tuple observations (gymnasium.wrappers.FlattenObservation) "
            f"and reduce images to a few features first."
        )
    dim = observation_space.shape[0]
    if observation_bounds is None:
        low = np.asarray(observation_space.low, dtype=np.float64)
        high = np.asarray(observation_space.high, dtype=np.float64)
        source = "the observation space"
    else:
        try:
            low_in, high_in = observation_bounds
        except (TypeError, ValueError):
            raise ValueError(
                f"observation_bounds must be a pair (low, high) of scalars or length-{dim} sequences, "
                f"got {observation_bounds!r}"
            ) from None
        try:
            low = np.broadcast_to(np.asarray(low_in, dtype=np.float64), (dim,)).copy()
            high = np.broadcast_to(np.asarray(high_in, dtype=np.float64), (dim,)).copy()
        except (TypeError, ValueError):
            raise ValueError(
                f"observation_bounds must be a pair (low, high) of scalars or length-{dim} sequences, "
                f"got {observation_bounds!r}"
            ) from None
        source = "observation_bounds"
    bad = ~(np.isfinite(low) & np.isfinite(high))
    if bad.any():
        dims = np.flatnonzero(bad).tolist()
        raise ValueError(
            f"{source} is unbounded on dimension(s) {dims} (low={low[bad].tolist()}, high={high[bad].tolist()}); "
            f"a rule base needs a finite box. Pass observation_bounds=(low, high) with the range the "
            f"inputs really take, e.g. observation_bounds=({low.tolist()}, {high.tolist()}) with the "
            f"infinite entries replaced."
        )
    with np.errstate(over="ignore"):
        huge = ~np.isfinite(high - low)
    if huge.any():
        dims = np.flatnonzero(huge).tolist()
        raise ValueError(
            f"{source} on dimension(s) {dims} spans a width that does not fit in a float (low="
            f"{low[huge].tolist()}, high={high[huge].tolist()}); give the range the inputs really take"
        )
    flat = ~(high - low >= MIN_OBSERVATION_WIDTH)
    if flat.any():
        dims = np.flatnonzero(flat).tolist()
        raise ValueError(
            f"{source} has zero or negative width on dimension(s) {dims} (low={low[flat].tolist()}, "
            f"high={high[flat].tolist()}), or one narrower than {MIN_OBSERVATION_WIDTH:g} (the lattice "
            f"scale would overflow); each input needs low < high. Drop constant inputs, widen the bounds "
            f"or rescale the input in a wrapper."
        )
    return low, high


def action_width(action_space: spaces.Space) -> int:
    """Numbers per action: 1 for Discrete, the Box's dimension otherwise."""
    if isinstance(action_space, spaces.Box) and len(action_space.shape) == 1:
        return int(action_space.shape[0])
    return 1


def _centres_per_dimension(action_space: spaces.Space, action_centres: int | Sequence | None) -> list | None:
    """Per Box action dimension, a count or a list of values; None for a Discrete space.

    Raises the ValueErrors for unsupported spaces and for action_centres that do not fit them.
    """
    if isinstance(action_space, spaces.Discrete):
        start, n = int(action_space.start), int(action_space.n)
        if max(abs(start), abs(start + n - 1)) >= MAX_DISCRETE_END:
            raise ValueError(
                f"the Discrete action space's actions {start} .. {start + n - 1} are beyond +-2**53, "
                f"where neighbouring actions are the same float; use Discrete({n}) (start 0) and "
                f"shift the actions in a wrapper"
            )
        if action_centres is not None:
            raise ValueError(
                "action_centres applies to Box action spaces only; a Discrete space's actions are the centres"
            )
        return None
    if not (isinstance(action_space, spaces.Box) and len(action_space.shape) == 1):
        raise ValueError(
            f"HFQL supports Discrete and 1-D Box action spaces, got {action_space}. "
            f"Wrap MultiDiscrete/MultiBinary actions into one Discrete action, or flatten the Box."
        )
    if not (np.isfinite(action_space.low).all() and np.isfinite(action_space.high).all()):
        raise ValueError(f"the action space {action_space} must be bounded for HFQL's action centres")
    low, high = (
        np.asarray(action_space.low, dtype=np.float64),
        np.asarray(action_space.high, dtype=np.float64),
    )
    if (np.abs(low) > MAX_ACTION_BOUND).any() or (np.abs(high) > MAX_ACTION_BOUND).any():
        raise ValueError(
            f"the action space's bounds (low={low.tolist()}, high={high.tolist()}) exceed +-{MAX_ACTION_BOUND:g}, "
            f"where the action centres stop being finite, exact numbers; rescale the actions in a wrapper "
            f"(gymnasium.wrappers.RescaleAction) to the range they really take"
        )
    if (low > high).any():
        raise ValueError(f"the action space's low {low.tolist()} exceeds its high {high.tolist()}")
    dim = action_space.shape[0]
    spec = 3 if action_centres is None else action_centres
    per_dim = [spec] * dim if isinstance(spec, (int, np.integer)) else list(spec)
    if len(per_dim) != dim:
        raise ValueError(
            f"action_centres has {len(per_dim)} entries but the action space has {dim} dimensions; "
            f"give one count or one list of values per dimension"
        )
    return per_dim


def candidate_count(action_space: spaces.Space, action_centres: int | Sequence | None) -> int:
    """J, the number of candidate actions :func:`action_centres_of` would build, without building them."""
    per_dim = _centres_per_dimension(action_space, action_centres)
    if per_dim is None:
        return int(action_space.n)  # type: ignore[attr-defined]
    count = 1
    for entry in per_dim:
        count *= int(entry) if isinstance(entry, (int, np.integer)) else len(entry)
    return count


def action_centres_of(action_space: spaces.Space, action_centres: int | Sequence | None) -> np.ndarray:
    """The J candidate actions, shape (J, action_dim): every rule picks one of them.

    Box: per dimension a count (evenly spaced from low to high, default 3: low, middle, high)
    or explicit values; the candidates are all their combinations. Discrete: each action.
    """
    per_dim = _centres_per_dimension(action_space, action_centres)
    if per_dim is None:
        n, start = action_space.n, action_space.start  # type: ignore[attr-defined]
        return np.arange(n, dtype=np.float64)[:, None] + float(start)
    low = np.asarray(action_space.low, dtype=np.float64)  # type: ignore[attr-defined]
    high = np.asarray(action_space.high, dtype=np.float64)  # type: ignore[attr-defined]
    axes = []
    for k, entry in enumerate(per_dim):
        if isinstance(entry, (int, np.integer)):
            if entry < 2:
                raise ValueError(
                    f"action_centres[{k}] = {entry}: need at least 2 candidate values per dimension"
                )
            axes.append(np.linspace(low[k], high[k], int(entry)))
        else:
            values = np.asarray(entry, dtype=np.float64)
            if values.ndim != 1 or len(values) < 1 or ((values < low[k]) | (values > high[k])).any():
                raise ValueError(
                    f"action_centres[{k}] = {entry!r} must be a list of values inside [{low[k]}, {high[k]}]"
                )
            axes.append(values)
    # Every combination, first dimension outermost (itertools.product's order), built as one array.
    grids = np.meshgrid(*axes, indexing="ij")
    return np.stack(grids, axis=-1).reshape(-1, len(axes)).astype(np.float64)


# -- the box a rule base partitions (observation_bounds=None/"auto") --
WARMUP_STEPS = 2_000  # env steps (summed over the VecEnv's envs) of the warm-up rollout
MARGIN = 0.1  # measured ranges are widened by this share of their span on each side


def normalised_bounds(env: VecEnv | None) -> tuple[np.ndarray, np.ndarray] | None:
    """``(-clip_obs, clip_obs)`` per input when ``env`` is (or wraps) a VecNormalize of observations."""
    if env is None:
        return None
    normaliser = unwrap_vec_normalize(env)
    if normaliser is None or not normaliser.norm_obs:
        return None
    shape = env.observation_space.shape
    assert shape is not None
    clip = float(normaliser.clip_obs)
    return np.full(shape, -clip), np.full(shape, clip)


def measure_bounds(
    env: VecEnv, steps: int = WARMUP_STEPS, margin: float = MARGIN
) -> tuple[np.ndarray, np.ndarray]:
    """Each input's range over ``steps`` env steps of uniformly random actions, widened by ``margin``.

    The rollout starts with ``env.reset()`` and counts the true last observation of every episode
    that ends. An input that never moved gets a range of 1 on either side of its value.
    """
    observations = [np.asarray(env.reset(), dtype=np.float64)]
    for _ in range(max(math.ceil(steps / env.num_envs), 1)):
        actions = np.array([env.action_space.sample() for _ in range(env.num_envs)])
        obs, _, dones, infos = env.step(actions)
        observations.append(np.asarray(obs, dtype=np.float64))
        for idx in np.flatnonzero(dones):
            observations.append(np.asarray(infos[idx]["terminal_observation"], dtype=np.float64)[None])
    seen = np.concatenate(observations).reshape(-1, env.observation_space.shape[0])  # type: ignore[index]
    seen = seen[np.isfinite(seen).all(axis=1)]
    if seen.shape[0] == 0:
        raise ValueError(
            "observation_bounds could not be measured: every observation of the warm-up rollout was "
            "NaN or infinite; fix the environment or pass observation_bounds=(low, high)"
        )
    low, high = seen.min(axis=0), seen.max(axis=0)
    span = high - low
    widen = np.where(span > 0, margin * span, 1.0)
    return low - widen, high + widen


__all__ = [
    "MARGIN",
    "MAX_ACTION_BOUND",
    "MAX_DISCRETE_END",
    "MIN_OBSERVATION_WIDTH",
    "WARMUP_STEPS",
    "measure_bounds",
    "normalised_bounds",
]
