"""A cell-to-candidates index of a hierarchical rule base: which rules can be active where.

The lattice is cut into a fixed grid of cells (each root cell halved ``levels`` times per
dimension, at most ``INDEX_CELLS`` cells in all). Each cell lists, in node order, the rules
whose support meets it; the match set of a point is then the rules of its cell with mu > 0,
found without descending the hierarchy (``match.match_set``). The index is derived data: it
is rebuilt from the geometry after every split (``rebuild_index``) and whenever a policy's
arrays are (re)bound, and it is never saved. If a rule base ever needs more entries than
were allocated, the index marks itself invalid and the match set falls back to the descent.
"""

from __future__ import annotations

import numba
import numpy as np

from sb3_hfql.rulebase.geometry import (
    CRISP,
    ENTRIES_PER_CELL,
    ENTRIES_PER_NODE,
    INDEX_CELLS,
    INDEX_FIELDS,
    INDEX_LEVELS,
    N_NODES,
    UNIT,
    RuleBase,
)


def index_arrays(kind: int, root_shape: np.ndarray, capacity: int, tilings: int = 1) -> dict[str, np.ndarray]:
    """Empty index arrays for a rule base; a uniform one (no room to grow) gets none."""
    root_cells = np.asarray(root_shape, dtype=np.int64) - (0 if kind == CRISP else 1)
    n_roots = int(tilings) * int(np.prod(root_shape))
    grows = capacity > n_roots
    levels = 0
    if grows:
        while levels < INDEX_LEVELS and int(np.prod(root_cells << (levels + 1))) <= INDEX_CELLS:
            levels += 1
    cell_shape = root_cells << levels if grows else np.ones_like(root_cells)
    d = cell_shape.shape[0]
    strides = np.ones(d, dtype=np.int64)
    for k in range(d - 2, -1, -1):
        strides[k] = strides[k + 1] * cell_shape[k + 1]
    n_cells = int(np.prod(cell_shape))
    entries = ENTRIES_PER_CELL * n_cells + ENTRIES_PER_NODE * capacity if grows else 1
    return {
        "cell_shape": cell_shape.astype(np.int64),
        "cell_strides": strides,
        # cells per lattice unit: a power of two, so cell numbers are exact
        "cell_scale": np.full(d, 2.0**levels / UNIT),
        "cell_start": np.zeros(n_cells + 1, dtype=np.int64),
        "cell_rules": np.zeros(entries, dtype=np.int64),
        "index_valid": np.zeros(1, dtype=np.int64),
    }


@numba.njit(cache=True, inline="always")
def cell_of(t, rulebase):
    """The index cell holding lattice point t (clipped into the lattice)."""
    cell = 0
    for k in range(t.shape[0]):
        m = min(max(int(t[k] * rulebase.cell_scale[k]), 0), rulebase.cell_shape[k] - 1)
        cell += m * rulebase.cell_strides[k]
    return cell


@numba.njit(cache=True, inline="always")
def _cell_range(rulebase, node, k):
    """First and last cell on dimension k that the support (c - w, c + w) of node meets."""
    scale = rulebase.cell_scale[k]
    low = rulebase.centre[node, k] - rulebase.width[node, k]
    high = rulebase.centre[node, k] + rulebase.width[node, k]
    first = max(int(np.floor(low * scale)), 0)
    last = min(int(np.ceil(high * scale)) - 1, rulebase.cell_shape[k] - 1)
    return first, last


@numba.njit(cache=True, inline="always")
def _n_cells_of(rulebase, node):
    total = 1
    for k in range(rulebase.centre.shape[1]):
        first, last = _cell_range(rulebase, node, k)
        total *= max(last - first + 1, 0)
    return total


@numba.njit(cache=True, inline="always")
def _nth_cell(rulebase, node, m):
    """The m-th cell (C order) of the box of cells that node's support meets."""
    cell = 0
    for k in range(rulebase.centre.shape[1] - 1, -1, -1):
        first, last = _cell_range(rulebase, node, k)
        extent = last - first + 1
        cell += (first + m % extent) * rulebase.cell_strides[k]
        m //= extent
    return cell


@numba.njit(cache=True)
def rebuild_index(rulebase):
    """Recompute every cell's list of candidate rules (node order) from the geometry.

    Counting sort in place: count per cell, prefix sums, fill using the starts as cursors,
    then shift the starts back. Marks the index invalid if the entries do not fit.
    """
    starts = rulebase.cell_start
    entries = rulebase.cell_rules
    n_cells = starts.shape[0] - 1
    rulebase.index_valid[0] = 0
    if entries.shape[0] <= 1:  # a uniform rule base has no index
        return False
    n_nodes = rulebase.counts[N_NODES]
    starts[:] = 0
    for node in range(n_nodes):
        if rulebase.alive[node] == 1:
            for m in range(_n_cells_of(rulebase, node)):
                starts[_nth_cell(rulebase, node, m) + 1] += 1
    for c in range(n_cells):
        starts[c + 1] += starts[c]
    if starts[n_cells] > entries.shape[0]:
        return False
    for node in range(n_nodes):
        if rulebase.alive[node] == 1:
            for m in range(_n_cells_of(rulebase, node)):
                cell = _nth_cell(rulebase, node, m)
                entries[starts[cell]] = node
                starts[cell] += 1
    for c in range(n_cells, 0, -1):
        starts[c] = starts[c - 1]
    starts[0] = 0
    rulebase.index_valid[0] = 1
    return True


def index_reference(rulebase) -> list[list[int]]:
    """Each cell's candidate rules by brute force: alive rules whose support meets the cell."""
    shape = np.asarray(rulebase.cell_shape)
    size = 1.0 / np.asarray(rulebase.cell_scale)  # lattice units per cell
    n_nodes = int(rulebase.counts[N_NODES])
    cells = []
    for flat in range(int(np.prod(shape))):
        position = np.array(np.unravel_index(flat, tuple(shape)))
        low, high = position * size, (position + 1) * size
        listed = []
        for node in range(n_nodes):
            if rulebase.alive[node] != 1:
                continue
            c, w = rulebase.centre[node], rulebase.width[node]
            if np.all((c - w < high) & (c + w > low)):
                listed.append(node)
        cells.append(listed)
    return cells


def make_rulebase(
    kind: int,
    obs_low: np.ndarray,
    obs_high: np.ndarray,
    lattice_high: np.ndarray,
    arrays: dict,
    tiling_offset: np.ndarray | None = None,
) -> RuleBase:
    """Bundle arrays (numpy views, typically of a policy's tensors) for the kernels.

    ``tiling_offset``: the (T, d) shifts of the grid's copies (``geometry.tiling_offsets``); None:
    one grid. The cell-to-candidates index is allocated and built here from the
    geometry; it belongs to this bundle alone.
    """
    d = arrays["centre"].shape[1]
    offsets = (
        np.zeros((1, d)) if tiling_offset is None else np.ascontiguousarray(tiling_offset, dtype=np.float64)
    )
    index = index_arrays(kind, arrays["root_shape"], arrays["centre"].shape[0], offsets.shape[0])
    rulebase = RuleBase(
        int(kind),
        np.ascontiguousarray(obs_low, dtype=np.float64),
        np.ascontiguousarray(obs_high, dtype=np.float64),
        np.ascontiguousarray(lattice_high, dtype=np.float64),
        arrays["root_shape"],
        arrays["root_strides"],
        offsets,
        arrays["centre"],
        arrays["width"],
        arrays["weight"],
        arrays["alive"],
        arrays["child_start"],
        arrays["child_count"],
        arrays["child_index"],
        arrays["counts"],
        *(index[name] for name in INDEX_FIELDS),
    )
    rebuild_index(rulebase)
    return rulebase
