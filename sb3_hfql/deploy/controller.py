"""The greedy controller of a trained model as plain data, the one input every exporter reads.

``greedy_controller(model)`` reads the policy's rule base and returns a :class:`GreedyController`:
the inputs with their ranges, each alive rule's membership terms (triangles, or rectangles for
crisp cells, in observation units and on the rule lattice), its weight, its q row and its greedy
candidate, the candidate actions and the action space's kind and bounds. Nothing in it refers
to torch, numba or the policy: an exporter writes it out, and the tests replay it.

What ``predict(obs, deterministic=True)`` computes, and every exporter reproduces
---------------------------------------------------------------------------------
1. Each input is mapped onto the lattice, ``t = (x - low) * (lattice_high / (high - low))``,
   and clipped into ``[0, lattice_high]`` (crisp rule bases: ``[0, lattice_high - 0.5]``, so the
   top bound stays in the last half-open cell). Observations outside the bounds therefore act
   as the nearest point on the bounds.
2. Activation ``mu_i = w_i * prod_k S_ik(t_k)``, with ``S = 1 - |t - c| / h`` inside the open
   support ``|t - c| < h`` of a triangle (0 outside) and ``S = 1`` on the half-open cell
   ``c - h <= t < c + h`` of a crisp rule. Grown (hierarchical) rules are ordinary rules with
   narrower supports and weights; the parents they replaced are no longer rules, so overlapping
   rules of different depths simply add up. The match set is every rule with ``mu_i > 0``.
3. ``mu`` is normalised, ``mu_i * (1 / sum mu)``. An empty match set (possible only in a
   crafted rule base) acts with no rules: Box actions blend to 0 (then step 4 clips that into the
   candidates' range), Discrete actions take candidate 0.
4. Box actions: ``a_k = sum_i mu_i centre[g_i, k]`` (centre of sums, eq. 3) with ``g_i`` the
   rule's greedy candidate (the first largest of its q row), clipped into the candidates' range
   on each dimension and then into the action space's bounds. Discrete actions: the first
   ``j`` with the largest blended value ``sum_i mu_i q[i, j]``; the action is that index ``j``
   (as ``predict`` returns it).

``match`` says how the kernels enumerate the match set, which fixes the order of the sums (and
so the last bits of a Box action): ``"grid"`` for a uniform rule base without a cell index (the
2**d corners of the root cell around the point, dimension 0 the fastest-changing bit), ``"list"``
otherwise (the alive rules in node order, as the cell index of a grown rule base lists them). A
grown rule base whose index overflowed (``rulebase.index``) descends the hierarchy instead; its
sums then run in another order, which can change a Box action's last bits (never more than
rounding).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces

from sb3_hfql.angles import input_names as angle_input_names
from sb3_hfql.rulebase.geometry import CRISP, N_NODES, N_RULES, UNIT


class DeployError(ValueError):
    """A model, or a file, that a deploy format cannot carry faithfully; the message says why."""


@dataclass(frozen=True)
class InputVariable:
    """One observation input: its name and the bounds the rule base partitions."""

    name: str
    low: float
    high: float


@dataclass(frozen=True)
class Term:
    """One rule's membership function on one input, in observation units.

    ``kind`` is ``"triangle"`` (``start`` < ``peak`` < ``end``: 0 at the ends, 1 at the peak) or
    ``"rectangle"`` (1 on ``[start, end)``, ``peak`` its middle). ``lattice_centre`` and
    ``lattice_half_width`` are the same set on the rule lattice, exactly as the kernels hold it.
    """

    kind: str
    start: float
    peak: float
    end: float
    lattice_centre: float
    lattice_half_width: float


@dataclass(frozen=True)
class ControllerRule:
    """An alive rule: IF every input is its term THEN the greedy candidate, with this weight."""

    node: int
    terms: tuple[Term, ...]
    weight: float
    q: tuple[float, ...]
    greedy: int


@dataclass(frozen=True)
class GreedyController:
    """The greedy policy of a rule base as plain data (see the module docstring for the maths).

    :param inputs: the observation inputs and their bounds
    :param membership: ``"triangular"`` or ``"crisp"``
    :param rules: the alive rules in node order
    :param candidates: (J, action_dim) candidate actions (Discrete: ``start + j``, one column)
    :param action_kind: ``"box"`` or ``"discrete"``
    :param action_low: the action space's lower bounds (Box) / ``[start]`` (Discrete)
    :param action_high: the upper bounds (Box) / ``[start + n - 1]`` (Discrete)
    :param action_names: one name per output (Box: per action dimension; Discrete: per candidate)
    :param lattice_high: (d,) top of the lattice on each input
    :param root_shape: (d,) initial sets per input
    :param match: ``"grid"`` or ``"list"``, the kernels' order of the match set
    :param hierarchical: whether the rule base was built to grow (a budget ``max_rules``)
    :param n_splits: how many rules specialisation retired (0: the initial grid)
    """

    inputs: tuple[InputVariable, ...]
    membership: str
    rules: tuple[ControllerRule, ...]
    candidates: np.ndarray
    action_kind: str
    action_low: np.ndarray
    action_high: np.ndarray
    action_names: tuple[str, ...]
    lattice_high: np.ndarray
    root_shape: np.ndarray
    match: str
    hierarchical: bool
    n_splits: int

    @property
    def n_inputs(self) -> int:
        return len(self.inputs)

    @property
    def discrete(self) -> bool:
        return self.action_kind == "discrete"

    @property
    def action_dim(self) -> int:
        """Numbers one call of the controller returns: the Box's width, or 1 (the index)."""
        return 1 if self.discrete else int(self.candidates.shape[1])

    @property
    def n_candidates(self) -> int:
        return int(self.candidates.shape[0])

    @property
    def obs_low(self) -> np.ndarray:
        return np.array([v.low for v in self.inputs], dtype=np.float64)

    @property
    def obs_high(self) -> np.ndarray:
        return np.array([v.high for v in self.inputs], dtype=np.float64)

    @property
    def candidate_low(self) -> np.ndarray:
        """Per action dimension the smallest candidate (the centre of sums is clipped to it)."""
        return np.asarray(self.candidates.min(axis=0), dtype=np.float64)

    @property
    def candidate_high(self) -> np.ndarray:
        return np.asarray(self.candidates.max(axis=0), dtype=np.float64)

    def arrays(self) -> dict[str, np.ndarray]:
        """The rules as arrays: lattice ``centre``/``half_width`` (R, d), ``weight`` (R,), ``q`` (R, J),
        ``greedy`` (R,) int64 and ``consequent`` (R, action_dim) = the greedy candidate."""
        d = self.n_inputs
        centre = np.array([[t.lattice_centre for t in r.terms] for r in self.rules], dtype=np.float64)
        width = np.array([[t.lattice_half_width for t in r.terms] for r in self.rules], dtype=np.float64)
        greedy = np.array([r.greedy for r in self.rules], dtype=np.int64)
        return {
            "centre": centre.reshape(-1, d),
            "half_width": width.reshape(-1, d),
            "weight": np.array([r.weight for r in self.rules], dtype=np.float64),
            "q": np.array([r.q for r in self.rules], dtype=np.float64).reshape(-1, self.n_candidates),
            "greedy": greedy,
            "consequent": self.candidates[greedy].reshape(-1, self.candidates.shape[1]),
        }

    def act(self, observations: np.ndarray) -> np.ndarray:
        """The controller's actions for (n, d) observations, in numpy (a reference for the tests):
        (n, action_dim) floats for Box, (n,) int64 indices for Discrete."""
        obs = np.asarray(observations, dtype=np.float64).reshape(-1, self.n_inputs)
        a = self.arrays()
        low, high, top = self.obs_low, self.obs_high, self.lattice_high.copy()
        if self.membership == "crisp":
            top = top - 0.5
        t = np.clip((obs - low) * (self.lattice_high / (high - low)), 0.0, top)
        mu = np.broadcast_to(a["weight"], (obs.shape[0], len(self.rules))).copy()
        for k in range(self.n_inputs):
            c, w = a["centre"][:, k], a["half_width"][:, k]
            tk = t[:, k : k + 1]
            if self.membership == "crisp":
                mu *= (tk >= c - w) & (tk < c + w)
            else:
                gap = np.abs(tk - c)
                mu *= np.where(gap < w, 1.0 - gap / np.where(w > 0, w, 1.0), 0.0)
        total = mu.sum(axis=1)
        covered = total > 0.0
        mu = mu * (1.0 / np.where(covered, total, 1.0))[:, None]
        if self.discrete:
            values = np.where(covered[:, None], mu @ a["q"], 0.0)
            return np.argmax(values, axis=1).astype(np.int64)
        blend = np.where(covered[:, None], mu @ a["consequent"], 0.0)
        blend = np.clip(blend, self.candidate_low, self.candidate_high)
        return np.clip(blend, self.action_low, self.action_high)


def _names(given: Sequence[str] | None, count: int, prefix: str, what: str) -> tuple[str, ...]:
    if given is None:
        return tuple(f"{prefix}{k}" for k in range(count))
    names = tuple(str(n) for n in given)
    if len(names) != count:
        raise DeployError(f"{what} needs {count} names, got {len(names)}: {list(names)}")
    for name in names:
        if not name.isidentifier() or not name.isascii():
            raise DeployError(
                f"{what} name {name!r} is not usable in every format; use letters, digits and _ "
                f"(not starting with a digit)"
            )
    if len(set(names)) != len(names):
        raise DeployError(f"{what} names must differ, got {list(names)}")
    return names


def greedy_controller(
    model: Any, input_names: Sequence[str] | None = None, action_names: Sequence[str] | None = None
) -> GreedyController:
    """The greedy controller of an HFQL model (or of its FuzzyQPolicy) as plain data.

    :param model: an :class:`~sb3_hfql.HFQL` model, or its ``policy``
    :param input_names: one name per observation input (default ``x0, x1, ...``)
    :param action_names: Box: one name per action dimension (default ``a0, ...``); Discrete: one per
        candidate action (default ``q0, ...``, the per-candidate outputs of the FLL/FIS exports)
    """
    policy = getattr(model, "policy", model)
    rulebase = policy.rulebase
    d = int(policy.layout.n_dims)
    low = np.asarray(rulebase.obs_low, dtype=np.float64)
    high = np.asarray(rulebase.obs_high, dtype=np.float64)
    if not (np.isfinite(low).all() and np.isfinite(high).all()):
        raise DeployError(
            f"the rule base's observation bounds {low.tolist()} .. {high.tolist()} are not finite; "
            f"a deployed controller needs finite input ranges (train with observation_bounds=...)"
        )
    lattice_high = np.asarray(rulebase.lattice_high, dtype=np.float64).copy()
    crisp = int(rulebase.kind) == CRISP
    n_nodes = int(rulebase.counts[N_NODES])
    n_roots = int(policy.layout.n_roots)  # the grid's rules, once per tiling
    centres = np.asarray(policy.centres_np, dtype=np.float64).copy()
    discrete = bool(policy.discrete)
    q = np.asarray(policy.acting_learner().q, dtype=np.float64)
    alive = np.flatnonzero(np.asarray(rulebase.alive[:n_nodes]) == 1)
    if len(alive) != int(rulebase.counts[N_RULES]):
        raise DeployError(
            f"the rule base counts {int(rulebase.counts[N_RULES])} rules but {len(alive)} nodes are alive; "
            f"it is inconsistent (reload it from a save or export that validates)"
        )
    pairs = tuple(getattr(policy, "angle_pairs", ()))
    names = angle_input_names(d + len(pairs), pairs) if input_names is None and pairs else None
    names = names or _names(input_names, d, "x", "input_names")
    inputs = tuple(InputVariable(names[k], float(low[k]), float(high[k])) for k in range(d))
    step = (high - low) / lattice_high  # observation units per lattice unit

    rules = []
    for node in alive:
        terms = []
        for k in range(d):
            c = float(rulebase.centre[node, k])
            w = float(rulebase.width[node, k])
            terms.append(
                Term(
                    kind="rectangle" if crisp else "triangle",
                    start=float(low[k] + (c - w) * step[k]),
                    peak=float(low[k] + c * step[k]),
                    end=float(low[k] + (c + w) * step[k]),
                    lattice_centre=c,
                    lattice_half_width=w,
                )
            )
        row = q[node]
        greedy = int(np.argmax(row))  # the first largest, as kernels.greedy_index
        rules.append(
            ControllerRule(
                int(node), tuple(terms), float(rulebase.weight[node]), tuple(map(float, row)), greedy
            )
        )

    space = policy.action_space
    if discrete:
        start = int(getattr(space, "start", 0))
        action_low = np.array([float(start)])
        action_high = np.array([float(start + int(space.n) - 1)])
        outputs = _names(action_names, centres.shape[0], "q", "action_names")
    elif isinstance(space, spaces.Box):
        action_low = np.asarray(space.low, dtype=np.float64).reshape(-1).copy()
        action_high = np.asarray(space.high, dtype=np.float64).reshape(-1).copy()
        outputs = _names(action_names, centres.shape[1], "a", "action_names")
    else:  # pragma: no cover - the policy refuses other spaces
        raise DeployError(f"action space {space} is neither Discrete nor Box")
    grid_order = (
        int(rulebase.index_valid[0]) == 0
        and policy.layout.tilings == 1  # tiled copies are matched rule by rule ("list")
        and n_nodes == n_roots
        and len(alive) == n_roots
    )
    return GreedyController(
        inputs=inputs,
        membership="crisp" if crisp else "triangular",
        rules=tuple(rules),
        candidates=centres,
        action_kind="discrete" if discrete else "box",
        action_low=action_low,
        action_high=action_high,
        action_names=outputs,
        lattice_high=lattice_high,
        root_shape=np.asarray(rulebase.root_shape, dtype=np.int64).copy(),
        match="grid" if grid_order else "list",
        hierarchical=bool(policy.layout.hierarchical),
        n_splits=n_nodes - n_roots,
    )


__all__ = [
    "UNIT",
    "ControllerRule",
    "DeployError",
    "GreedyController",
    "InputVariable",
    "Term",
    "greedy_controller",
]
