"""The one validation of a rule base that enters the library, whichever way it comes.

``HFQL.load`` and ``set_parameters`` (through ``FuzzyQPolicy.load_state_dict``),
``HFQL.from_export`` (``serialization.load_export``) and ``HFQL.from_rules`` call
:func:`validate_rule_base` before any kernel sees the arrays. Numpy only: no numba, no torch.

What the kernels assume, and which property below makes it hold
----------------------------------------------------------------
``match_set`` (``rulebase/match.py``) writes into buffers sized by the layout, not by the
arrays: a search stack of ``child_capacity + 1`` entries and match sets of ``node_capacity``
entries. It takes the roots of the grid cell straight from ``root_shape``/``root_strides``
(each root once: the corners of a cell are distinct), pushes the children of every active
internal node, and marks popped nodes with a stamp so that a node reached twice is taken once.

- Stack: each used child slot belongs to exactly one internal node (child ranges in bounds and
  pairwise disjoint, ``slots <= child_capacity``), and a node's children are pushed only when it
  is taken, which happens once (roots are never anyone's child, so a root is not reached again
  through the stack; every other node is stamped). One descent therefore pushes at most
  ``slots`` entries.
- Match set: a rule joins it when taken, so at most once; it holds at most ``n_rules <=
  node_capacity`` entries.
- Indices: every root index the grid computes is below ``n_roots`` (the root grid equals the
  policy's own); every child index is a used node (``< n_nodes <= node_capacity``), so ``q``,
  ``stamp`` and the statistics are indexed in bounds; alive nodes have no children and internal
  nodes have some (``alive`` holds only 0 and 1).
- Termination and depth: the child graph is acyclic and every used node is reachable from the
  roots; a child's support lies inside its parent's and is narrower in some input, and widths
  are powers of two in [1, root width], so a descent is at most ``LATTICE_LEVELS`` steps deep
  per input. A merged twin legitimately has two parents and may have a lower index than one of
  them, so acyclicity is proven by a topological sort, not by index order.
- Arithmetic: every float is finite; weights lie in [MIN_WEIGHT, MAX_WEIGHT] (0 would hide a
  whole subtree, a negative weight would make mu negative, a subnormal one underflows mu to 0
  where a rule covers a point, so a Box action would be 0/0; a grown rule base's weights are
  products and sums of halves, far inside those bounds); centres and widths lie on the integer lattice, so
  splits stay exact; counts (raw-score samples, visits, activation mass, sums of squares) are
  non-negative, which ``raw_score_sd`` and the expansion scores rely on.
- The static arrays (bounds, lattice, candidate actions, root grid) and the roots' geometry
  equal the policy's own, which its layout and workspaces were built from.
- ``n_rules <= max_rules`` for a hierarchical rule base (``specialise`` grows only below it).

Not proven: that the rules cover every point. A grown rule base always does (a split's children
cover their parent's support), but a crafted one may shrink a child and leave a hole. The kernels
define that case instead (``kernels.find_match_set``): a point no rule covers has an empty match
set, so its values are 0, a Discrete action is the first candidate, a Box action the point of the
candidates' range nearest 0; a step from it updates nothing and a step into it bootstraps 0.

Each failure is a ValueError naming the array and the broken property.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from sb3_hfql.rulebase.geometry import LATTICE_LEVELS, N_CHILD_SLOTS, N_NODES, N_RULES, RuleBaseLayout

# Arrays that training never changes: they must equal the policy's own.
STATIC_ARRAYS = ("obs_low", "obs_high", "lattice_high", "candidate_actions", "root_shape", "root_strides")
# Columns that are counts or sums of squares, so never negative: kernels.VISITS and
# kernels.ACTIVATION of rule_stats, kernels.RAW_N and kernels.RAW_SUM_SQ of raw_scores
# (a test checks these against the kernels; this module does not import numba).
RULE_STAT_COUNT_COLUMNS = (0, 1)
# Rule weights: mu = weight * (memberships in [0, 1], at least 2**-n_inputs somewhere in a
# partition), so these keep every mu, and mu times a candidate action, a normal float.
MIN_WEIGHT = 1e-200
MAX_WEIGHT = 1e200
RAW_SCORE_COUNT_COLUMNS = (0, 2)


# q_average_steps' buffers (registered only when it is set): the moving average of q that the greedy
# policy reads, and how many node rows of it are in step with the rule base (rows a split adds
# after that take their q when first read: FuzzyQPolicy._sync_average_rows).
AVERAGE_BUFFERS = ("q_average", "q_average_rows")


class RuleBaseError(ValueError):
    """A rule base that breaks a property the kernels rely on (see the module docstring)."""


class StateKeysError(RuleBaseError, RuntimeError):
    """A state dict with missing or unexpected buffers: a RuntimeError too, as torch's strict
    ``load_state_dict`` (and so SB3's ``set_parameters(exact_match=True)``) raises for them."""


def _fail(name: str, prop: str, seen: str) -> RuleBaseError:
    return RuleBaseError(f"array {name!r} breaks '{prop}': {seen}")


def _first(mask: np.ndarray) -> int:
    return int(np.flatnonzero(mask)[0])


def validate_rule_base(
    arrays: Mapping[str, np.ndarray], reference: Mapping[str, np.ndarray], layout: RuleBaseLayout
) -> None:
    """Prove the properties of the module docstring for ``arrays``, or raise a RuleBaseError.

    :param arrays: every buffer of a FuzzyQPolicy, as numpy arrays (the candidate state)
    :param reference: the policy's own buffers: their names, dtypes and shapes, and the values of
        the static arrays and of the roots' geometry
    :param layout: the policy's layout (membership, grid, budget, capacities)
    """
    _check_names_dtypes_shapes(arrays, reference)
    for name in STATIC_ARRAYS:
        if name in reference and not np.array_equal(arrays[name], reference[name]):
            raise _fail(
                name,
                "equal to the policy's own (the spaces and hyperparameters fix it)",
                f"{np.ravel(arrays[name]).tolist()[:6]} where the policy has "
                f"{np.ravel(reference[name]).tolist()[:6]}",
            )
    for name, array in arrays.items():
        if array.dtype.kind == "f" and not np.isfinite(array).all():
            where = np.argwhere(~np.isfinite(array))[0].tolist()
            raise _fail(name, "all floats finite", f"{array[tuple(where)]} at index {where}")
    n_nodes, n_rules, slots = _check_counts(arrays, layout)
    used = slice(0, n_nodes)
    alive = arrays["alive"]
    internal = np.flatnonzero(alive[used] == 0)
    children, owners = _check_child_ranges(arrays, internal, slots)
    _check_children(children, owners, layout.n_roots, n_nodes)
    _check_acyclic_and_reachable(arrays, children, owners, layout, n_nodes)
    _check_geometry(arrays, reference, children, owners, layout, n_nodes)
    weights = arrays["weight"][used]
    outside = ~((weights >= MIN_WEIGHT) & (weights <= MAX_WEIGHT))
    if outside.any():
        node = _first(outside)
        raise _fail(
            "weight",
            f"within [{MIN_WEIGHT:g}, {MAX_WEIGHT:g}] for every node (positive, not subnormal)",
            f"node {node} has weight {float(arrays['weight'][node])!r}",
        )
    for name, columns in (("rule_stats", RULE_STAT_COUNT_COLUMNS), ("raw_scores", RAW_SCORE_COUNT_COLUMNS)):
        if name in arrays:
            counts = arrays[name][..., list(columns)]
            if (counts < 0).any():
                where = np.argwhere(counts < 0)[0].tolist()
                value = counts[tuple(where)]
                where[-1] = columns[where[-1]]  # the array's own column
                raise _fail(name, "counts non-negative", f"{value} at index {where}")


def _check_names_dtypes_shapes(arrays: Mapping[str, np.ndarray], reference: Mapping[str, np.ndarray]) -> None:
    missing, extra = sorted(set(reference) - set(arrays)), sorted(set(arrays) - set(reference))
    # Only the average's buffers differ: one side was built with q_average_steps, the other without.
    hint = (
        "; the two were built with and without q_average_steps: give both the same q_average_steps"
        if set(missing + extra) <= set(AVERAGE_BUFFERS)
        else ""
    )
    if missing:
        raise StateKeysError(f"the rule base lacks the policy buffer(s) {missing}{hint}")
    if extra:
        raise StateKeysError(f"the rule base holds {extra}, which this policy does not have{hint}")
    for name, ref in reference.items():
        array = arrays[name]
        if not isinstance(array, np.ndarray):
            raise _fail(name, "a numeric array", f"got {type(array).__name__}")
        if array.dtype != ref.dtype:
            raise _fail(name, f"dtype {ref.dtype}", f"it has dtype {array.dtype}")
        if array.shape != ref.shape:
            raise _fail(
                name,
                f"shape {ref.shape} (what the hyperparameters describe)",
                f"it has shape {array.shape}",
            )


def _check_counts(arrays: Mapping[str, np.ndarray], layout: RuleBaseLayout) -> tuple[int, int, int]:
    counts, alive, child_count = arrays["counts"], arrays["alive"], arrays["child_count"]
    n_nodes, n_rules, slots = (int(counts[k]) for k in (N_NODES, N_RULES, N_CHILD_SLOTS))
    capacity, n_roots = layout.node_capacity, layout.n_roots
    if not n_roots <= n_nodes <= capacity:
        raise _fail(
            "counts",
            "n_roots <= n_nodes <= capacity",
            f"{n_nodes} nodes, {n_roots} roots, capacity {capacity}",
        )
    if not 0 <= slots <= layout.child_capacity:
        raise _fail(
            "counts", "0 <= child slots <= child capacity", f"{slots} slots, capacity {layout.child_capacity}"
        )
    if not np.isin(alive, (0, 1)).all():
        node = _first(~np.isin(alive, (0, 1)))
        raise _fail("alive", "only 0 and 1", f"node {node} holds {alive[node]}")
    if alive[n_nodes:].any() or child_count[n_nodes:].any():
        name = "alive" if alive[n_nodes:].any() else "child_count"
        node = n_nodes + _first(arrays[name][n_nodes:] != 0)
        raise _fail(name, "unused nodes blank", f"node {node} is beyond the {n_nodes} used nodes")
    alive_count = int(alive[:n_nodes].sum())
    if alive_count != n_rules:
        raise _fail(
            "counts", "n_rules == alive nodes", f"counts says {n_rules} rules, 'alive' marks {alive_count}"
        )
    if layout.max_rules is not None and n_rules > layout.max_rules:
        raise _fail("counts", "n_rules <= max_rules", f"{n_rules} rules with max_rules={layout.max_rules}")
    if "q_average_rows" in arrays:  # q_average_steps: the rows of the average in step with q
        rows = int(arrays["q_average_rows"][0])
        if not 0 <= rows <= n_nodes:
            raise _fail("q_average_rows", "0 <= rows <= n_nodes", f"{rows} rows with {n_nodes} nodes")
    return n_nodes, n_rules, slots


def _check_child_ranges(
    arrays: Mapping[str, np.ndarray], internal: np.ndarray, slots: int
) -> tuple[np.ndarray, np.ndarray]:
    """Alive nodes have no children, internal ones some, and the internal nodes' child ranges
    partition the used slots. Returns (child, owner) of every used slot."""
    alive, start, count = arrays["alive"], arrays["child_start"], arrays["child_count"]
    n_nodes = int(arrays["counts"][N_NODES])
    leaves = np.flatnonzero(alive[:n_nodes] == 1)
    if (count[leaves] != 0).any():
        node = int(leaves[_first(count[leaves] != 0)])
        raise _fail("child_count", "alive nodes have no children", f"rule {node} lists {count[node]}")
    starts, counts = start[internal], count[internal]
    if (counts < 1).any():
        node = int(internal[_first(counts < 1)])
        raise _fail(
            "child_count", "internal nodes have children", f"internal node {node} lists {count[node]}"
        )
    # clipped before they are added, so a crafted int64 cannot overflow the sum
    outside = (starts < 0) | (np.clip(starts, 0, slots + 1) + np.clip(counts, 0, slots + 1) > slots)
    if outside.any():
        node = int(internal[_first(outside)])
        raise _fail(
            "child_start",
            "child ranges inside the used slots",
            f"node {node} lists slots [{start[node]}, {start[node]} + {count[node]}) of {slots}",
        )
    order = np.argsort(starts, kind="stable")
    ends = starts[order] + counts[order]
    overlap = ends[:-1] > starts[order][1:]
    if overlap.any():
        k = _first(overlap)
        a, b = int(internal[order[k]]), int(internal[order[k + 1]])
        raise _fail(
            "child_start",
            "child ranges pairwise disjoint (each slot has one parent)",
            f"the ranges of nodes {a} and {b} overlap",
        )
    if int(counts.sum()) != slots:
        raise _fail(
            "child_count",
            "every used slot belongs to an internal node",
            f"the internal nodes list {int(counts.sum())} children but counts says {slots} slots are used",
        )
    owners = np.empty(slots, dtype=np.int64)
    for_slot = np.repeat(internal[order], counts[order])
    owners[_slot_range(starts[order], counts[order])] = for_slot
    return arrays["child_index"][:slots], owners


def _slot_range(starts: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """The slots start[k] .. start[k] + count[k] - 1 of every k, concatenated."""
    total = int(counts.sum())
    offsets = np.repeat(starts - np.cumsum(counts) + counts, counts)
    return offsets + np.arange(total)


def _check_children(children: np.ndarray, owners: np.ndarray, n_roots: int, n_nodes: int) -> None:
    outside = (children < 0) | (children >= n_nodes)
    if outside.any():
        slot = _first(outside)
        raise _fail(
            "child_index", "children are used nodes", f"slot {slot} names node {children[slot]} of {n_nodes}"
        )
    roots = children < n_roots
    if roots.any():
        slot = _first(roots)
        raise _fail(
            "child_index",
            "roots are never anyone's child",
            f"slot {slot} makes root {children[slot]} a child of node {owners[slot]}",
        )
    _, first_index, repeats = np.unique(owners * n_nodes + children, return_index=True, return_counts=True)
    if (repeats > 1).any():
        slot = int(first_index[_first(repeats > 1)])
        raise _fail(
            "child_index",
            "children of one node distinct",
            f"node {owners[slot]} lists node {children[slot]} more than once",
        )


def _check_acyclic_and_reachable(
    arrays: Mapping[str, np.ndarray],
    children: np.ndarray,
    owners: np.ndarray,
    layout: RuleBaseLayout,
    n_nodes: int,
) -> None:
    """A topological sort from the roots, layer by layer (Kahn): every used node is reached, the
    graph has no cycle, and no node is deeper than the lattice allows."""
    n_roots = layout.n_roots
    indegree = np.bincount(children, minlength=n_nodes)
    orphans = np.flatnonzero(indegree[n_roots:] == 0)
    if orphans.size:
        raise _fail(
            "child_index",
            "every used node reachable from the roots",
            f"node {n_roots + int(orphans[0])} is used but nobody's child",
        )
    start, count = arrays["child_start"], arrays["child_count"]
    max_depth = LATTICE_LEVELS * layout.n_dims
    remaining = indegree.copy()
    frontier = np.arange(n_roots)
    depth = 0
    reached = n_roots
    while True:
        parents = frontier[count[frontier] > 0]
        if parents.size == 0:
            break
        kids = arrays["child_index"][_slot_range(start[parents], count[parents])]
        np.subtract.at(remaining, kids, 1)
        frontier = np.unique(kids[remaining[kids] == 0])
        depth += 1
        reached += frontier.size
        if depth > max_depth and frontier.size:
            raise _fail(
                "child_index",
                f"depth at most {max_depth} ({LATTICE_LEVELS} halvings per input)",
                f"node {int(frontier[0])} lies deeper",
            )
    if reached != n_nodes:
        stuck = int(np.flatnonzero(remaining > 0)[0])
        raise _fail(
            "child_index",
            "the child graph is acyclic",
            f"node {stuck} lies on or below a cycle (a descent from the roots never finishes it)",
        )


def _check_geometry(
    arrays: Mapping[str, np.ndarray],
    reference: Mapping[str, np.ndarray],
    children: np.ndarray,
    owners: np.ndarray,
    layout: RuleBaseLayout,
    n_nodes: int,
) -> None:
    centre, width = arrays["centre"][:n_nodes], arrays["width"][:n_nodes]
    n_roots = layout.n_roots
    for name, array in (("centre", centre), ("width", width)):
        if not np.array_equal(array[:n_roots], reference[name][:n_roots]):
            node = _first((array[:n_roots] != reference[name][:n_roots]).any(axis=1))
            raise _fail(name, "roots are the initial grid", f"root {node} is {array[node].tolist()}")
    top = arrays["lattice_high"]
    # The roots equal the initial grid (above); a shifted tiling's top sets lie past lattice_high.
    grown = centre[n_roots:]
    off_lattice = (grown != np.floor(grown)) | (grown < 0) | (grown > top)
    if off_lattice.any():
        node, k = np.argwhere(off_lattice)[0].tolist()
        node += n_roots
        raise _fail(
            "centre", "integers on the lattice [0, lattice_high]", f"node {node} input {k}: {centre[node, k]}"
        )
    root_width = reference["width"][:n_roots].max(axis=0)
    mantissa, _ = np.frexp(width)
    bad_width = (mantissa != 0.5) | (width < 1) | (width > root_width)
    if bad_width.any():
        node, k = np.argwhere(bad_width)[0].tolist()
        raise _fail(
            "width",
            "powers of two in [1, root width]",
            f"node {node} input {k}: {width[node, k]} (root width {root_width[k]})",
        )
    parent_c, parent_w = centre[owners], width[owners]
    child_c, child_w = centre[children], width[children]
    outside = ((child_c - child_w < parent_c - parent_w) | (child_c + child_w > parent_c + parent_w)).any(
        axis=1
    )
    not_narrower = ~(child_w < parent_w).any(axis=1)
    for mask, prop in (
        (outside, "a child's support inside its parent's"),
        (not_narrower, "a child narrower than its parent"),
    ):
        if mask.any():
            slot = _first(mask)
            raise _fail(
                "centre",
                prop,
                f"node {children[slot]} (centre {child_c[slot].tolist()}, width {child_w[slot].tolist()}) "
                f"below node {owners[slot]} (centre {parent_c[slot].tolist()}, width {parent_w[slot].tolist()})",
            )


def worst_case_descent(arrays: Mapping[str, np.ndarray], n_roots: int) -> tuple[int, int]:
    """Slow, obvious reference of match_set's buffer use: (largest stack, match-set size).

    Plain Python, with every node taken as active (the worst case of any observation): each
    root once, then match_set's stack and stamps. ``validate_rule_base`` accepting ``arrays``
    must imply a stack of at most ``child_capacity + 1`` and at most ``node_capacity`` rules.
    """
    alive, start = arrays["alive"].tolist(), arrays["child_start"].tolist()
    count, child = arrays["child_count"].tolist(), arrays["child_index"].tolist()
    stack: list[int] = []
    taken: set[int] = set()
    largest = matched = 0

    def take(node: int) -> None:
        nonlocal matched, largest
        if alive[node] == 1:
            matched += 1
            return
        for c in range(count[node]):
            stack.append(child[start[node] + c])
        largest = max(largest, len(stack))

    for root in range(n_roots):
        take(root)
    while stack:
        node = stack.pop()
        if node in taken:
            continue
        taken.add(node)
        take(node)
    return largest, matched


__all__ = [
    "AVERAGE_BUFFERS",
    "RAW_SCORE_COUNT_COLUMNS",
    "RULE_STAT_COUNT_COLUMNS",
    "STATIC_ARRAYS",
    "RuleBaseError",
    "StateKeysError",
    "validate_rule_base",
    "worst_case_descent",
]
