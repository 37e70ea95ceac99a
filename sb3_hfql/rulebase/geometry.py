"""Rule-base geometry: the lattice every rule lives on, and the arrays that hold the rules.

Observations are mapped onto an integer lattice before any membership is computed. On a
dimension with ``K`` initial partitions the lattice runs from 0 to ``(K - 1) * UNIT``
(triangular sets, one rule per grid node) or ``K * UNIT`` (crisp sets, one rule per cell),
with ``UNIT = 2**LATTICE_LEVELS``. Every rule centre and half-width is an integer on that
lattice, so splitting a rule (halving its width) and recognising two identical rules are
exact, with no floating-point drift between depths.

A rule base is a set of nodes. Nodes ``0 .. n_roots - 1`` are the initial uniform grid in
C order (with ``tilings`` T > 1, T copies of it one after the other, copy k shifted by
``tiling_offsets(layout)[k]``: fuzzy tile coding, ours, see ``tiling_offsets``);
specialisation turns an alive node (a rule) into an internal node whose children cover its
support. Only alive nodes are rules; internal nodes stay as an index so that the
match set is found by descending from the roots, at a cost that grows with the active rules,
not with the total.
"""

from __future__ import annotations

import math
from collections import namedtuple
from dataclasses import dataclass

import numpy as np

from sb3_hfql.config import MAX_TILINGS, MEMBERSHIPS, format_bytes, memory_limit

CRISP = MEMBERSHIPS["crisp"]
TRIANGULAR = MEMBERSHIPS["triangular"]

# Depth limit per dimension: a width of 2**20 lattice units can be halved 20 times.
LATTICE_LEVELS = 20
UNIT = float(2**LATTICE_LEVELS)

# Columns of ``RuleBase.counts``.
N_NODES, N_RULES, N_CHILD_SLOTS = 0, 1, 2

RuleBase = namedtuple(
    "RuleBase",
    [
        "kind",  # int: CRISP or TRIANGULAR
        "obs_low",  # (d,) observation bounds
        "obs_high",  # (d,)
        "lattice_high",  # (d,) top of the lattice on each dimension
        "root_shape",  # (d,) int64 initial partitions per dimension
        "root_strides",  # (d,) int64 C-order strides of the root grid
        "tiling_offset",  # (T, d) lattice shift of each copy of the root grid (T = 1: one grid, shift 0)
        "centre",  # (capacity, d) lattice centre of each node
        "width",  # (capacity, d) lattice half-width (support is centre +- width)
        "weight",  # (capacity,) rule weight: the height of its membership function
        "alive",  # (capacity,) int64 1 for a rule, 0 for an internal or unused node
        "child_start",  # (capacity,) int64 first slot of the node's children in child_index
        "child_count",  # (capacity,) int64
        "child_index",  # (child_capacity,) int64
        "counts",  # (3,) int64 n_nodes, n_rules, child slots used
        # The cell-to-candidates index (rulebase.index), derived from the above, never saved:
        "cell_shape",  # (d,) int64 cells per dimension
        "cell_strides",  # (d,) int64 C-order strides of the cells
        "cell_scale",  # (d,) cells per lattice unit
        "cell_start",  # (n_cells + 1,) int64 first entry of each cell in cell_rules
        "cell_rules",  # (entries,) int64 candidate rules of each cell, in node order
        "index_valid",  # (1,) int64 1 once built and complete; 0: match sets descend instead
    ],
)


INDEX_FIELDS = RuleBase._fields[-6:]


@dataclass(frozen=True)
class RuleBaseLayout:
    """Everything that fixes the shape of a rule base's arrays.

    :param membership: ``"triangular"`` (fuzzy, FQL/HFQL) or ``"crisp"`` (a table, QL/HQL)
    :param grid: initial partitions on each observation dimension
    :param max_rules: rule budget of a hierarchical rule base; ``None`` keeps the grid uniform
    :param tilings: copies of the uniform grid, each shifted by a fraction of a set (1: the grid alone)
    """

    membership: str
    grid: tuple[int, ...]
    max_rules: int | None
    tilings: int = 1

    @property
    def kind(self) -> int:
        return MEMBERSHIPS[self.membership]

    @property
    def n_dims(self) -> int:
        return len(self.grid)

    @property
    def grid_rules(self) -> int:
        """Rules of one copy of the initial grid."""
        return math.prod(int(g) for g in self.grid)  # a Python int: no overflow however large

    @property
    def n_roots(self) -> int:
        """The initial rules: the grid's, once per tiling."""
        return int(self.tilings) * self.grid_rules

    @property
    def hierarchical(self) -> bool:
        return self.max_rules is not None

    @property
    def node_capacity(self) -> int:
        if not self.hierarchical:
            return self.n_roots
        # Each split retires one rule and keeps it as an index node: 4x the budget leaves
        # room for the internal nodes while bounding memory by the budget.
        return self.n_roots + 4 * int(self.max_rules or 0)

    @property
    def child_capacity(self) -> int:
        return 0 if not self.hierarchical else 3 * self.node_capacity

    def array_bytes(self, n_actions: int, action_dim: int, n_envs: int = 1, traces: bool = False) -> int:
        """Bytes of the arrays this layout allocates: the policy's buffers, its predict workspace
        and a learning workspace for ``n_envs`` envs (with eligibility traces if ``traces``).

        Computed from the sizes alone (Python integers), before anything is allocated.
        """
        nodes, slots, d, j = self.node_capacity, self.child_capacity, self.n_dims, int(n_actions)
        rule_arrays = nodes * (2 * d + 4) + slots  # centre, width; weight, alive, child start/count
        learner = nodes * (j + 3 * j + j + RULE_STAT_COLUMNS_BOUND)  # q, raw scores, convergence, stats
        workspace = nodes + slots + 5 * nodes  # stamps, search stack, two match sets
        training = n_envs * 5 * nodes + (n_envs * nodes * (j + 1) if traces else 0)
        candidates = j * int(action_dim)
        # the cell-to-candidates index (rulebase.index) of a rule base that grows: at most
        # max(INDEX_CELLS, roots) cells, ENTRIES_PER_CELL entries each and ENTRIES_PER_NODE per node
        cells = max(INDEX_CELLS, self.n_roots) if nodes > self.n_roots else 0
        index = (ENTRIES_PER_CELL + 1) * cells + ENTRIES_PER_NODE * nodes if cells else 0
        return 8 * (rule_arrays + learner + 2 * workspace + training + candidates + index)

    def lattice_high(self) -> np.ndarray:
        grid = np.asarray(self.grid, dtype=np.float64)
        return (grid - 1.0) * UNIT if self.kind == TRIANGULAR else grid * UNIT


# Upper bound on the cells of an index, and on the halvings of a root cell per dimension.
INDEX_CELLS = 1024
INDEX_LEVELS = 6
# Entries allocated per cell on average (a mountain-car rule base of 100 grown triangular
# rules needs about 9), plus a few per node for rules finer than a cell.
ENTRIES_PER_CELL = 16
ENTRIES_PER_NODE = 4


# Columns of the per-rule statistics counted by array_bytes: an upper bound on kernels.N_RULE_STATS
# (checked by a test), so this numba-free module need not import the kernels.
RULE_STAT_COLUMNS_BOUND = 16


def validate_grid(membership: str, grid: tuple[int, ...], max_rules: int | None, tilings: int = 1) -> None:
    """Raise a ValueError naming the problem if the layout cannot be built."""
    if isinstance(tilings, bool) or int(tilings) != tilings or not 1 <= tilings <= MAX_TILINGS:
        raise ValueError(f"tilings must be a whole number in [1, {MAX_TILINGS}], got {tilings!r}")
    if tilings > 1 and max_rules is not None:
        raise ValueError(
            f"tilings={tilings} averages shifted copies of a uniform grid, but max_rules={max_rules} makes "
            f"the rule base grow; pass max_rules=None (or tilings=1 to grow)"
        )
    if membership not in MEMBERSHIPS:
        raise ValueError(f"membership must be one of {sorted(MEMBERSHIPS)}, got {membership!r}")
    smallest = 2 if membership == "triangular" else 1
    for dim, count in enumerate(grid):
        if isinstance(count, bool) or int(count) != count or count < smallest:
            raise ValueError(
                f"grid[{dim}] = {count!r}: a {membership} partition needs an integer of at least "
                f"{smallest} sets per dimension"
            )
    n_roots = math.prod(int(g) for g in grid)
    if max_rules is not None and (isinstance(max_rules, bool) or int(max_rules) != max_rules):
        raise ValueError(f"max_rules must be a whole number of rules or None, got {max_rules!r}")
    if max_rules is not None and max_rules < n_roots:
        raise ValueError(
            f"max_rules={max_rules} is smaller than the initial grid {tuple(grid)} of {n_roots} rules; "
            f"raise max_rules or start from a coarser grid (e.g. grid={smallest})"
        )


def check_memory(
    layout: RuleBaseLayout, n_actions: int, action_dim: int, n_envs: int = 1, traces: bool = False
) -> int:
    """The bytes ``layout`` needs (see ``array_bytes``); a ValueError naming grid/max_rules when that
    is above :func:`sb3_hfql.config.memory_limit`, raised before anything is allocated."""
    needed = layout.array_bytes(n_actions, action_dim, n_envs, traces)
    limit = memory_limit()
    if needed > limit:
        grid = f"grid={layout.grid if len(set(layout.grid)) > 1 else layout.grid[0]}"
        if len(layout.grid) > 1:
            grid += f" over {len(layout.grid)} inputs"
        sizes = f"{layout.n_roots:,} initial rules"
        if layout.tilings > 1:
            sizes += f" over {layout.tilings} tilings"
        if layout.max_rules is not None:
            sizes += f", max_rules={layout.max_rules:,}"
        raise ValueError(
            f"the rule base would need {format_bytes(needed)} for its arrays ({grid}: {sizes}, "
            f"{n_actions:,} candidate actions), above the limit of {format_bytes(limit)}; lower grid"
            f"{', tilings' if layout.tilings > 1 else ''} or max_rules (a hierarchical rule base grows from a coarse grid), use fewer action_centres, "
            f"or raise the limit with the environment variable SB3_HFQL_MEMORY_LIMIT (bytes)"
        )
    return needed


# Fuzzy tile coding (ours, issue 18's learner levers; not the paper's): T copies of the uniform grid,
# copy k shifted on input i by ((k * d_i) mod T) / T of a set's spacing, the asymmetric displacement
# of tile coding (Miller & Glanz 1996; Sutton & Barto 2018, section 9.5.4). d_i is the i-th odd
# number coprime with T (1, 3, 5, 7, ... for a power of two; 1, 5, 7, 11, ... for T = 3 or 6), so
# that on every input the T copies sit at T distinct shifts and no two of them share a set boundary
# (with 2 i + 1 itself, T = 3 would leave input 1 unshifted in every copy). The shifts are rounded
# onto the integer lattice.
# Every rule is a triangle (or cell) as before, and the match set is the union of the copies' with
# activations normalised over all of them (kernels.find_match_set): Q(x, a) is the average of the
# copies' values, weighted by how well each covers x. Copies shifted upwards leave the strip below
# their first centre covered by that one set alone (fuzzy: partly; crisp: not at all), where the
# unshifted copy 0 carries more of the weight; sets past the top bound are cut by the clipping.


def tiling_displacements(n_dims: int, tiles: int) -> np.ndarray:
    """(n_dims,) displacement of each input: the first ``n_dims`` odd numbers coprime with ``tiles``."""
    found: list[int] = []
    candidate = 1
    while len(found) < n_dims:
        if math.gcd(candidate, tiles) == 1:
            found.append(candidate)
        candidate += 2
    return np.array(found, dtype=np.int64)


def tiling_offsets(layout: RuleBaseLayout) -> np.ndarray:
    """(tilings, d) lattice shift of each copy of the grid (row 0 is 0: the grid itself)."""
    tiles = int(layout.tilings)
    k = np.arange(tiles, dtype=np.int64)[:, None]
    displacement = tiling_displacements(layout.n_dims, tiles)[None, :]
    return np.round(((k * displacement) % tiles) / tiles * UNIT).astype(np.float64)


def initial_arrays(layout: RuleBaseLayout) -> dict[str, np.ndarray]:
    """The arrays of a fresh rule base: the uniform root grid, room for growth."""
    d = layout.n_dims
    capacity = layout.node_capacity
    shape = np.asarray(layout.grid, dtype=np.int64)
    strides = np.ones(d, dtype=np.int64)
    for k in range(d - 2, -1, -1):
        strides[k] = strides[k + 1] * shape[k + 1]

    centre = np.zeros((capacity, d), dtype=np.float64)
    width = np.zeros((capacity, d), dtype=np.float64)
    index = np.indices(layout.grid).reshape(d, -1).T.astype(np.float64)
    grid_centre = index * UNIT if layout.kind == TRIANGULAR else (index + 0.5) * UNIT
    for tile, offset in enumerate(tiling_offsets(layout)):
        rows = slice(tile * layout.grid_rules, (tile + 1) * layout.grid_rules)
        centre[rows] = grid_centre + offset
    width[: layout.n_roots] = UNIT if layout.kind == TRIANGULAR else UNIT / 2
    weight = np.zeros(capacity, dtype=np.float64)
    weight[: layout.n_roots] = 1.0
    alive = np.zeros(capacity, dtype=np.int64)
    alive[: layout.n_roots] = 1
    counts = np.array([layout.n_roots, layout.n_roots, 0], dtype=np.int64)
    return {
        "root_shape": shape,
        "root_strides": strides,
        "centre": centre,
        "width": width,
        "weight": weight,
        "alive": alive,
        "child_start": np.zeros(capacity, dtype=np.int64),
        "child_count": np.zeros(capacity, dtype=np.int64),
        "child_index": np.zeros(max(layout.child_capacity, 1), dtype=np.int64),
        "counts": counts,
    }
