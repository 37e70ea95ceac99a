"""What observation and action spaces mean for a rule base.

Which spaces HFQL accepts (with errors that say how to fix the rest), and the box a rule base
partitions when the observation space does not give a usable one:
``observation_bounds="auto"`` (and the default, for inputs the space leaves unbounded, and a given
box, for its infinite entries) measures
each input's range from a short warm-up rollout of random actions, widened by a margin; when
the env is a :class:`~stable_baselines3.common.vec_env.VecNormalize` that normalises
observations, ``"auto"`` takes ``[-clip_obs, clip_obs]`` instead (the space keeps the raw
bounds, but the observations HFQL sees are normalised and clipped there).

These choices are ours, not the paper's (its mountain car has fixed bounds).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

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


# -- tabular observation spaces: Discrete, MultiDiscrete, MultiBinary and Tuples of them --
def tabular_values(space: spaces.Space) -> tuple[tuple[int, int], ...] | None:
    """Per input, ``(start, n)`` (it takes the values start, ..., start + n - 1) for a tabular
    observation space; None for any other space.

    Discrete(n, start) is one input; MultiDiscrete(nvec, start) one per entry (flattened);
    MultiBinary(shape) one per bit (start 0, n 2); a Tuple of these the inputs of its
    components in order. Each input gets a crisp grid of exactly one cell per value.
    """
    if isinstance(space, spaces.Discrete):
        return ((int(space.start), int(space.n)),)
    if isinstance(space, spaces.MultiDiscrete):
        nvec = np.asarray(space.nvec).ravel()
        start = np.asarray(space.start).ravel()
        return tuple((int(s), int(n)) for s, n in zip(start, nvec, strict=True))
    if isinstance(space, spaces.MultiBinary):
        return ((0, 2),) * int(np.prod(space.shape))
    if isinstance(space, spaces.Tuple) and len(space.spaces) > 0:
        values: list[tuple[int, int]] = []
        for component in space.spaces:
            if isinstance(component, spaces.Tuple):
                return None
            inner = tabular_values(component)
            if inner is None:
                return None
            values.extend(inner)
        return tuple(values)
    return None


def tabular_sizes(space: spaces.Space) -> tuple[int, ...] | None:
    """Values per input of a tabular observation space (its table's shape); None otherwise."""
    values = tabular_values(space)
    return None if values is None else tuple(n for _, n in values)


def observation_inputs(space: spaces.Space) -> int:
    """Inputs of the rule base for ``space``: a Box's size, or a tabular space's components."""
    if isinstance(space, spaces.Discrete):
        return 1
    if isinstance(space, spaces.Tuple):
        values = tabular_values(space)
        return len(values) if values is not None else len(space.spaces)
    shape = getattr(space, "shape", None) or (1,)
    return math.prod(int(n) for n in shape)


def observation_rows(space: spaces.Space, observations: Any) -> np.ndarray:
    """A VecEnv's (or a batch of) observations as float64 rows, one input per column.

    A Tuple's components (one array per component, batched over the envs, as SB3's VecEnvs
    return them) become columns side by side; anything else is reshaped to (n, inputs).
    """
    if isinstance(space, spaces.Tuple):
        if all(np.ndim(part) <= 1 for part in observations) and all(
            isinstance(component, spaces.Discrete) for component in space.spaces
        ):  # Discrete components (Blackjack's): one column each
            stacked = np.array(observations, dtype=np.float64)  # (inputs,) or (inputs, n_envs)
            return stacked.reshape(1, -1) if stacked.ndim == 1 else np.ascontiguousarray(stacked.T)
        columns = [
            np.asarray(part, dtype=np.float64).reshape(-1, observation_inputs(component))
            for part, component in zip(observations, space.spaces, strict=True)
        ]
        return np.ascontiguousarray(np.concatenate(columns, axis=1))
    rows = np.asarray(observations, dtype=np.float64)
    if isinstance(space, (spaces.Discrete, spaces.MultiDiscrete, spaces.MultiBinary)):
        rows = rows.reshape(-1, observation_inputs(space))
    return np.ascontiguousarray(rows)


def tuple_observation_rows(space: spaces.Tuple, observation: Any) -> tuple[np.ndarray, bool]:
    """``predict``'s reading of a Tuple observation: ``(rows, vectorized)``.

    One observation is a tuple with one value per component (``(14, 10, 0)`` for Blackjack);
    a batch is a tuple of arrays, one per component, each with one entry per env (what SB3's
    VecEnvs return). An array of rows (n, inputs) or one row (inputs,) is read as it is.
    """
    d = observation_inputs(space)
    if isinstance(observation, np.ndarray):
        if observation.ndim not in (1, 2) or observation.shape[-1] != d:
            raise ValueError(
                f"HFQL's observation space is {space} ({d} inputs): an array observation must have shape "
                f"({d},) or (n, {d}), got shape {observation.shape}"
            )
        return np.asarray(observation, dtype=np.float64).reshape(-1, d), observation.ndim == 2
    if not isinstance(observation, (tuple, list)) or len(observation) != len(space.spaces):
        raise ValueError(
            f"HFQL's observation space is {space}: pass a tuple of {len(space.spaces)} values (one "
            f"observation) or of {len(space.spaces)} arrays with one entry per env (a batch), got "
            f"{observation!r}"[:500]
        )
    parts = [np.asarray(part) for part in observation]
    batched = [
        part.ndim > len(component.shape or ()) for part, component in zip(parts, space.spaces, strict=True)
    ]
    if len(set(batched)) > 1:
        raise ValueError(
            f"HFQL's observation space is {space}: some components of the tuple are batched and some are "
            f"not (shapes {[part.shape for part in parts]}); give every component one entry per env"
        )
    sizes = {part.shape[0] for part in parts} if batched[0] else {1}
    if len(sizes) > 1:
        raise ValueError(
            f"HFQL's observation space is {space}: the components hold different numbers of envs "
            f"(shapes {[part.shape for part in parts]})"
        )
    if any(part.dtype.kind not in "biuf" for part in parts):
        raise ValueError(f"HFQL observations must be numbers, got {observation!r}"[:500])
    return observation_rows(space, parts), batched[0]


def check_tabular_rows(space: spaces.Space, rows: np.ndarray) -> None:
    """Raise a ValueError naming the first value of ``rows`` (n, inputs) that is not one of the
    tabular space's values (a whole number in ``[start, start + n - 1]`` on its input)."""
    values = tabular_values(space)
    if values is None:
        return
    starts = np.array([s for s, _ in values], dtype=np.float64)
    ends = starts + np.array([n for _, n in values], dtype=np.float64) - 1
    bad = (rows < starts) | (rows > ends) | (rows != np.floor(rows))
    if bad.any():
        row, k = (int(v) for v in np.argwhere(bad)[0])
        raise ValueError(
            f"HFQL received the observation {rows[row].tolist()} (index {row}), whose input {k} = "
            f"{rows[row, k]:g} is not a value of the observation space {space}: input {k} takes the whole "
            f"numbers {int(starts[k])} to {int(ends[k])}"
        )


def observation_bounds_of(
    observation_space: spaces.Space, observation_bounds: tuple | None, finite: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """The box a rule base partitions: the space's bounds, or the user's where given.

    A tabular space (:func:`tabular_values`) gives ``[start - 0.5, start + n - 0.5]`` per input:
    its n crisp cells of width 1 are centred on its values. ``finite=False`` returns a given box
    as it is, infinite entries included (:func:`bounds_to_partition` measures those).
    """
    values = tabular_values(observation_space)
    if values is not None:
        if observation_bounds is not None:
            raise ValueError(
                f"observation_bounds={observation_bounds!r} does not apply to the tabular observation space "
                f"{observation_space}: its bounds are its values (one crisp cell each); drop observation_bounds"
            )
        starts = np.array([s for s, _ in values], dtype=np.float64)
        sizes = np.array([n for _, n in values], dtype=np.float64)
        return starts - 0.5, starts + sizes - 0.5
    if not isinstance(observation_space, spaces.Box) or len(observation_space.shape) != 1:
        raise ValueError(
            f"HFQL needs a 1-D Box observation space (a small vector of continuous inputs) or a "
            f"tabular one (Discrete, MultiDiscrete, MultiBinary, or a Tuple of them), got "
            f"{observation_space}. Flatten Dict observations and Tuples of Boxes "
            f"(gymnasium.wrappers.FlattenObservation) "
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
        if not finite:
            return low, high
    _refuse_inputs(
        ~(np.isfinite(low) & np.isfinite(high)),
        low,
        high,
        f"{source} is unbounded on dimension(s) {{dims}} (low={{low}}, high={{high}}); a rule base needs a "
        f"finite box. Pass observation_bounds=(low, high) with the range the inputs really take, e.g. "
        f"observation_bounds=({low.tolist()}, {high.tolist()}) with the infinite entries replaced.",
    )
    with np.errstate(over="ignore"):
        huge = ~np.isfinite(high - low)
    _refuse_inputs(
        huge,
        low,
        high,
        f"{source} on dimension(s) {{dims}} spans a width that does not fit in a float (low={{low}}, "
        f"high={{high}}); give the range the inputs really take",
    )
    _refuse_inputs(
        ~(high - low >= MIN_OBSERVATION_WIDTH),
        low,
        high,
        f"{source} has zero or negative width on dimension(s) {{dims}} (low={{low}}, high={{high}}), or one "
        f"narrower than {MIN_OBSERVATION_WIDTH:g} (the lattice scale would overflow); each input needs "
        f"low < high. Drop constant inputs, widen the bounds or rescale the input in a wrapper.",
    )
    return low, high


def _refuse_inputs(bad: np.ndarray, low: np.ndarray, high: np.ndarray, message: str) -> None:
    """A ValueError where ``bad`` holds for an input: ``message`` with ``{dims}``, ``{low}`` and
    ``{high}`` filled in with those inputs' indices and sides."""
    if bad.any():
        raise ValueError(
            message.format(dims=np.flatnonzero(bad).tolist(), low=low[bad].tolist(), high=high[bad].tolist())
        )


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


def check_action_space(action_space: spaces.Space) -> None:
    """The ValueError HFQL raises for an action space it cannot act in (before any rollout samples it)."""
    _centres_per_dimension(action_space, None)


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
BOUNDS_NOTICE = (
    "HFQL: measuring the observation bounds from {steps} random steps ({done} done in {seconds} s); "
    "pass observation_bounds=(low, high) to skip this warm-up"
)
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


class Rollout(NamedTuple):
    """What :func:`random_rollout` saw: its observations and the rewards of its steps."""

    observations: np.ndarray  # (n, inputs) float64, the true last observation of every episode included
    rewards: np.ndarray  # (n_steps * num_envs,) float64: every env's reward at every step


def random_rollout(
    env: VecEnv, steps: int, notice_after: float | None = None, notice: str = BOUNDS_NOTICE
) -> Rollout:
    """The observations of ``env.reset()`` and ``steps`` env steps (summed over the VecEnv's envs)
    of uniformly random actions, the true last observation of every episode that ends included, and
    the rewards of those steps. A rollout still running ``notice_after`` seconds in prints one line
    to stderr: ``notice`` with ``{steps}``, ``{done}`` and ``{seconds}`` filled in (what it does
    and how to skip it). It draws from the env and its action space: reseed afterwards. A
    VecNormalize among the wrappers is stepped with its ``training`` off, so its running statistics
    (perhaps loaded from a file) stay what they were; it still normalises what the rollout sees."""
    normaliser = unwrap_vec_normalize(env)
    if normaliser is None:
        return _random_rollout(env, steps, notice_after, notice)
    training, normaliser.training = normaliser.training, False
    try:
        return _random_rollout(env, steps, notice_after, notice)
    finally:
        normaliser.training = training


def _random_rollout(env: VecEnv, steps: int, notice_after: float | None, notice: str) -> Rollout:
    observations = [np.asarray(env.reset(), dtype=np.float64)]
    rewards = []
    n_steps = max(math.ceil(steps / env.num_envs), 1)
    start, noticed = time.monotonic(), notice_after is None
    for step in range(n_steps):
        if not noticed and time.monotonic() - start > notice_after:  # type: ignore[operator]
            noticed = True
            done, seconds = f"{step * env.num_envs:,}", f"{time.monotonic() - start:.0f}"
            print(
                notice.format(steps=f"{n_steps * env.num_envs:,}", done=done, seconds=seconds),
                file=sys.stderr,
                flush=True,
            )
        actions = np.array([env.action_space.sample() for _ in range(env.num_envs)])
        obs, reward, dones, infos = env.step(actions)
        observations.append(np.asarray(obs, dtype=np.float64))
        rewards.append(np.asarray(reward, dtype=np.float64).reshape(-1))
        for idx in np.flatnonzero(dones):
            observations.append(np.asarray(infos[idx]["terminal_observation"], dtype=np.float64)[None])
    seen = np.concatenate(observations).reshape(-1, env.observation_space.shape[0])  # type: ignore[index]
    return Rollout(seen, np.concatenate(rewards))


def random_observations(env: VecEnv, steps: int, notice_after: float | None = None) -> np.ndarray:
    """The observations of :func:`random_rollout` (the bounds' warm-up and the angle detection)."""
    return random_rollout(env, steps, notice_after).observations


def measure_bounds(
    env: VecEnv, steps: int = WARMUP_STEPS, margin: float = MARGIN, notice_after: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Each input's range over ``steps`` env steps of uniformly random actions, widened by ``margin``.

    The rollout starts with ``env.reset()`` and counts the true last observation of every episode
    that ends. An input that never moved gets a range of 1 on either side of its value. A rollout
    still running ``notice_after`` seconds in prints one line to stderr saying what it is doing.
    """
    seen = random_observations(env, steps, notice_after)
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
    "BOUNDS_NOTICE",
    "MARGIN",
    "MAX_ACTION_BOUND",
    "MAX_DISCRETE_END",
    "MIN_OBSERVATION_WIDTH",
    "WARMUP_STEPS",
    "Rollout",
    "bounds_to_partition",
    "check_action_space",
    "check_tabular_rows",
    "leaves_inputs_unbounded",
    "measure_bounds",
    "normalised_bounds",
    "observation_inputs",
    "observation_rows",
    "random_observations",
    "random_rollout",
    "tabular_sizes",
    "tabular_values",
    "tuple_observation_rows",
]


def leaves_inputs_unbounded(observation_bounds: Any) -> bool:
    """Whether a given box ``(low, high)`` has an infinite entry, which HFQL measures (None, "auto": no)."""
    if observation_bounds is None or isinstance(observation_bounds, str):
        return False
    return not all(np.isfinite(np.asarray(side, dtype=np.float64)).all() for side in observation_bounds)


def bounds_to_partition(
    mode: Any,
    space: spaces.Space,
    env: VecEnv | None,
    before_warm_up: Callable[[], Any] = lambda: None,
    notice_after: float | None = None,
) -> tuple[tuple[list[float], list[float]] | None, bool]:
    """The box ``observation_bounds=mode`` asks to measure, and whether a warm-up rollout ran for it
    (it draws from the env: reseed afterwards).

    ``mode`` None: the space's bounds, its unbounded inputs measured (None when it bounds every
    input); ``"auto"``: every input measured, within the space's finite bounds; a box ``(low,
    high)`` with infinite entries: those sides measured, the finite ones kept (None when every
    entry is finite: the box is used as given). None for a space that is not a 1-D Box (the policy
    refuses it or, tabular, needs no bounds). ``before_warm_up`` runs before the rollout (HFQL
    refuses an over-budget rule base there).
    """
    if not (isinstance(space, spaces.Box) and len(space.shape) == 1):
        return None, False
    given = mode not in (None, "auto")
    if given:  # check_observation_bounds made it a pair of numbers or of one number per input
        low, high = observation_bounds_of(space, mode, finite=False)
        unbounded = ~(np.isfinite(low) & np.isfinite(high))
        if not unbounded.any():
            return None, False
    else:
        low, high = np.asarray(space.low, dtype=np.float64), np.asarray(space.high, dtype=np.float64)
        unbounded = ~(np.isfinite(low) & np.isfinite(high))
        if mode is None and not unbounded.any():
            return None, False
    normalised = normalised_bounds(env) if mode == "auto" else None
    if normalised is not None:
        measured_low, measured_high = normalised
        return (measured_low.tolist(), measured_high.tolist()), False
    if env is None:
        source = "observation_bounds" if given else f"observation_bounds={mode!r} on an observation space"
        raise ValueError(
            f"{source} unbounded on input(s) {np.flatnonzero(unbounded).tolist()} needs an env to "
            f"measure the range from; pass observation_bounds=(low, high) with the range the inputs "
            f"really take"
        )
    before_warm_up()
    measured_low, measured_high = measure_bounds(env, notice_after=notice_after)
    if given:  # each finite side as given, each infinite one measured
        measured_low = np.where(np.isfinite(low), low, measured_low)
        measured_high = np.where(np.isfinite(high), high, measured_high)
        _refuse_inputs(
            ~(measured_low < measured_high),
            measured_low,
            measured_high,
            "observation_bounds on input(s) {dims}: the given side and the measured one cross (low={low}, "
            "high={high}; the random warm-up measured the infinite side); give both sides of these inputs",
        )
        return (measured_low.tolist(), measured_high.tolist()), True
    # Never wider than a finite bound of the space; under None, keep the space's finite bounds.
    keep = ~unbounded
    measured_low[keep] = low[keep] if mode is None else np.maximum(measured_low, low)[keep]
    measured_high[keep] = high[keep] if mode is None else np.minimum(measured_high, high)[keep]
    return (measured_low.tolist(), measured_high.tolist()), True
