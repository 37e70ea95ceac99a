"""Activation and match sets (paper section II): mu_i(x) = w_i * prod_k S_ik(x_k).

``to_lattice`` maps an observation onto the rule lattice, clipping it into the declared
bounds (points outside the bounds activate the edge rules). ``match_set`` finds every rule
with mu_i(x) > 0: in a grown rule base from the candidates its cell-to-candidates index
lists (``rulebase.index``), otherwise (a uniform grid, or an index that overflowed) from the
root grid and, below it, by descending the hierarchy. Either way its cost follows the active
rules. The ``*_reference`` functions are slow, obvious numpy versions the tests compare against.
"""

from __future__ import annotations

import numba
import numpy as np

from sb3_hfql.rulebase.geometry import CRISP, UNIT, RuleBase
from sb3_hfql.rulebase.index import cell_of


@numba.njit(cache=True, inline="always")
def to_lattice(observation, rulebase, out):
    """Lattice coordinates of one observation, clipped into the bounds."""
    for k in range(observation.shape[0]):
        span = rulebase.obs_high[k] - rulebase.obs_low[k]
        t = (observation[k] - rulebase.obs_low[k]) * (rulebase.lattice_high[k] / span)
        # Crisp cells are half-open: keep the top bound inside the last cell.
        top = rulebase.lattice_high[k] - 0.5 if rulebase.kind == CRISP else rulebase.lattice_high[k]
        out[k] = min(max(t, 0.0), top)


@numba.njit(cache=True, inline="always")
def membership(rulebase, node, t):
    """mu of one node at lattice point t (0 outside its support)."""
    mu = rulebase.weight[node]
    for k in range(t.shape[0]):
        c = rulebase.centre[node, k]
        w = rulebase.width[node, k]
        if rulebase.kind == CRISP:
            if t[k] < c - w or t[k] >= c + w:
                return 0.0
        else:
            gap = abs(t[k] - c)
            if gap >= w:  # outside the support: no division for the children a descent rejects
                return 0.0
            mu *= 1.0 - gap / w
    return mu


@numba.njit(cache=True, inline="always")
def _take(rulebase, node, mu, out_rules, out_mu, count, stack, n_stack):
    """An active node: a rule joins the match set, an internal node's children go on the stack."""
    if rulebase.alive[node] == 1:
        out_rules[count] = node
        out_mu[count] = mu
        return count + 1, n_stack
    start = rulebase.child_start[node]
    for c in range(rulebase.child_count[node]):
        stack[n_stack] = rulebase.child_index[start + c]
        n_stack += 1
    return count, n_stack


@numba.njit(cache=True, inline="always")
def match_set(t, rulebase, stamp, stamp_value, stack, out_rules, out_mu):
    """Fill out_rules/out_mu with the active rules at lattice point t; return their count."""
    if rulebase.index_valid[0] == 1:
        return _indexed_match_set(t, rulebase, out_rules, out_mu)
    return _descended_match_set(t, rulebase, stamp, stamp_value, stack, out_rules, out_mu)


@numba.njit(cache=True, inline="always")
def _indexed_match_set(t, rulebase, out_rules, out_mu):
    """The candidates of t's index cell with mu > 0, in node order."""
    cell = cell_of(t, rulebase)
    count = 0
    for e in range(rulebase.cell_start[cell], rulebase.cell_start[cell + 1]):
        node = rulebase.cell_rules[e]
        mu = membership(rulebase, node, t)
        if mu > 0.0:
            out_rules[count] = node
            out_mu[count] = mu
            count += 1
    return count


@numba.njit(cache=True, inline="always")
def _descended_match_set(t, rulebase, stamp, stamp_value, stack, out_rules, out_mu):
    """match_set without an index: the roots from t's position, then down the hierarchy.

    The roots' activations come straight from t's position in the root grid; internal
    nodes are descended. ``stamp`` (one int64 per node) and a fresh ``stamp_value`` per
    call mark visited nodes: a merged rule can hang below two parents and counts once.
    Buffer bounds hold for rule bases that ``rulebase.validate.validate_rule_base`` accepts.
    """
    d = t.shape[0]
    crisp = rulebase.kind == CRISP
    n_corners = 1 if crisp else 1 << d
    grid_rules = rulebase.root_strides[0] * rulebase.root_shape[0]
    count = 0
    n_stack = 0
    for tile in range(rulebase.tiling_offset.shape[0]):
        # Copy ``tile`` of the grid is shifted up by its offset: below its first centre (a shifted
        # copy's only uncovered side) position is negative and m is -1 there, a set that does not
        # exist. Copy 0 has offset 0, so t - 0.0 == t and m = int(position) as without tilings.
        for corner in range(n_corners):
            root = tile * grid_rules
            mu = 1.0
            for k in range(d):
                position = t[k] / UNIT  # exact: UNIT is a power of two
                if tile > 0:
                    position -= rulebase.tiling_offset[tile, k] / UNIT
                # t >= 0 and offsets < UNIT, so position > -1: its floor is -1 or int(position)
                m = int(position) if position >= 0.0 else -1
                if crisp:
                    m = min(m, rulebase.root_shape[k] - 1)
                    if m < 0:
                        mu = 0.0
                        break
                else:
                    m = min(max(m, 0 if tile == 0 else -1), rulebase.root_shape[k] - 2)
                    fraction = position - m
                    if (corner >> k) & 1:
                        m += 1
                        mu *= fraction
                    else:
                        mu *= 1.0 - fraction
                    if m < 0:
                        mu = 0.0
                        break
                root += m * rulebase.root_strides[k]
            mu *= rulebase.weight[root]
            if mu > 0.0:
                count, n_stack = _take(rulebase, root, mu, out_rules, out_mu, count, stack, n_stack)
    while n_stack > 0:
        n_stack -= 1
        node = stack[n_stack]
        if stamp[node] == stamp_value:
            continue
        stamp[node] = stamp_value
        mu = membership(rulebase, node, t)
        if mu > 0.0:
            count, n_stack = _take(rulebase, node, mu, out_rules, out_mu, count, stack, n_stack)
    return count


def memberships_reference(observation: np.ndarray, rulebase: RuleBase) -> np.ndarray:
    """mu_i(x) of every node (0 for internal nodes), by brute force over all nodes."""
    n_nodes = int(rulebase.counts[0])
    high = rulebase.lattice_high - (0.5 if rulebase.kind == CRISP else 0.0)
    span = rulebase.obs_high - rulebase.obs_low
    t = np.clip((observation - rulebase.obs_low) * (rulebase.lattice_high / span), 0.0, high)
    centre, width = rulebase.centre[:n_nodes], rulebase.width[:n_nodes]
    if rulebase.kind == CRISP:
        inside = (t >= centre - width) & (t < centre + width)
        mu = inside.all(axis=1).astype(np.float64)
    else:
        mu = np.clip(1.0 - np.abs(t - centre) / width, 0.0, None).prod(axis=1)
    return mu * rulebase.weight[:n_nodes] * (rulebase.alive[:n_nodes] == 1)
