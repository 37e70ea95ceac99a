"""Expansion policies and specialisation (paper section IV, Algorithm 2).

At the start of an episode the rule with the highest expansion score is replaced by more
specific children covering its support, until the rule budget is reached.

How children are made, and why. A triangular set of half-width w centred at c is exactly
the sum 0.5*T(c - w/2) + T(c) + 0.5*T(c + w/2) of three sets of half-width w/2 (the
refinement of a linear B-spline). Children therefore carry a rule weight (the height of
their membership function: 1 in the middle, 0.5 on the sides, multiplied per split
dimension) and inherit the parent's q row; the sum of their activations equals the
parent's at every point, so Q(x, j) for every j, V(x) and the greedy action are unchanged
by a split. Two side children of neighbouring rules can have the same support: they are
merged into one rule (weights add, q is the weight-average) when their greedy actions agree,
which keeps V exact; otherwise both stay. Crisp cells split into halves, which is exact too.
Children start with fresh statistics (no raw scores, convergence 0, no visits), so a new
rule must settle before it can be split again. Children of a triangular rule whose centre
lies outside the bounds are dropped: they have no activation inside them.
"""

from __future__ import annotations

from collections import namedtuple

import numba
import numpy as np

from sb3_hfql.config import EXPANSION_POLICIES, SPLIT_MODES
from sb3_hfql.kernels import (
    DISAGREEMENT,
    RAW_N,
    RAW_SUM,
    RAW_SUM_SQ,
    TD_ERROR,
    VISITS,
    greedy_index,
)
from sb3_hfql.rulebase.geometry import CRISP, N_CHILD_SLOTS, N_NODES, N_RULES

VARIANCE = EXPANSION_POLICIES["variance"]
TD_ERROR_POLICY = EXPANSION_POLICIES["td_error"]
DISAGREEMENT_POLICY = EXPANSION_POLICIES["disagreement"]
SPLIT_ALL, SPLIT_WIDEST = SPLIT_MODES["all"], SPLIT_MODES["widest"]

# specialise's settings, which do not change during a run (HFQL.expansion_settings).
Expansion = namedtuple(
    "Expansion", ["policy", "split_mode", "max_rules", "splits_per_episode", "min_samples"]
)


@numba.njit(cache=True)
def raw_score_sd(raw, i, j):
    """eq. 7: SD = sqrt((sum q^2 - (sum q)^2 / n) / n), clamped at 0 against round-off."""
    n = raw[i, j, RAW_N]
    if n < 1.0:
        return 0.0
    spread = (raw[i, j, RAW_SUM_SQ] - raw[i, j, RAW_SUM] ** 2 / n) / n
    return np.sqrt(max(spread, 0.0))


@numba.njit(cache=True)
def expansion_score(learner, i, policy, min_samples):
    """Score of rule i under an expansion policy; -1 when it has too little evidence."""
    stats = learner.rule_stats
    if stats[i, VISITS] < min_samples:
        return -1.0
    if policy == VARIANCE:  # the variance of a rule is that of its greedy action
        j = greedy_index(learner.q[i])
        if learner.raw_scores[i, j, RAW_N] < min_samples:
            return -1.0
        return raw_score_sd(learner.raw_scores, i, j)
    if policy == TD_ERROR_POLICY:
        return stats[i, TD_ERROR]
    return stats[i, DISAGREEMENT]


@numba.njit(cache=True)
def _split_dims(rulebase, node, mode, out):
    """Dimensions to split (width >= 2 lattice units left); returns how many."""
    d = rulebase.centre.shape[1]
    count = 0
    if mode == SPLIT_ALL:
        for k in range(d):
            if rulebase.width[node, k] >= 2.0:
                out[count] = k
                count += 1
        return count
    best = -1
    for k in range(d):  # the coarsest dimension of the rule, lowest index on ties
        if rulebase.width[node, k] >= 2.0 and (
            best < 0 or rulebase.width[node, k] > rulebase.width[node, best]
        ):
            best = k
    if best >= 0:
        out[0] = best
        count = 1
    return count


@numba.njit(cache=True)
def _find_alive_twin(rulebase, centre, width, greedy_row, q):
    """An alive rule with exactly this support whose greedy action equals greedy_row's."""
    n_nodes = rulebase.counts[N_NODES]
    d = centre.shape[0]
    target = greedy_index(greedy_row)
    for node in range(n_nodes):
        if rulebase.alive[node] != 1:
            continue
        same = True
        for k in range(d):
            if rulebase.centre[node, k] != centre[k] or rulebase.width[node, k] != width[k]:
                same = False
                break
        if same and greedy_index(q[node]) == target:
            return node
    return -1


@numba.njit(cache=True)
def split_rule(rulebase, learner, node, mode, max_rules):
    """Replace rule ``node`` by its children; False (nothing changed) if it cannot be split."""
    if rulebase.alive[node] != 1:  # only rules split; an internal node already has children
        return False
    d = rulebase.centre.shape[1]
    dims = np.empty(d, dtype=np.int64)
    n_split = _split_dims(rulebase, node, mode, dims)
    if n_split == 0:
        return False
    crisp = rulebase.kind == CRISP
    radix = 2 if crisp else 3
    n_combos = radix**n_split
    q = learner.q
    capacity = rulebase.centre.shape[0]

    centres = np.empty((n_combos, d))
    widths = np.empty((n_combos, d))
    factors = np.empty(n_combos)
    twins = np.full(n_combos, -1, dtype=np.int64)
    keep = np.zeros(n_combos, dtype=np.bool_)
    n_new = 0
    n_keep = 0
    for combo in range(n_combos):
        centres[combo] = rulebase.centre[node]
        widths[combo] = rulebase.width[node]
        factor = rulebase.weight[node]
        inside = True
        code = combo
        for s in range(n_split):
            k = dims[s]
            digit = code % radix
            code //= radix
            half = rulebase.width[node, k] / 2.0
            offset = (-1.0 if digit == 0 else 1.0) if crisp else float(digit - 1)
            c = rulebase.centre[node, k] + offset * half
            centres[combo, k] = c
            widths[combo, k] = half
            if not crisp:
                if digit != 1:
                    factor *= 0.5
                if c < 0.0 or c > rulebase.lattice_high[k]:
                    inside = False
        if not inside:
            continue
        keep[combo] = True
        n_keep += 1
        factors[combo] = factor
        if not crisp:
            twins[combo] = _find_alive_twin(rulebase, centres[combo], widths[combo], q[node], q)
        if twins[combo] < 0:
            n_new += 1

    n_nodes = rulebase.counts[N_NODES]
    slots = rulebase.counts[N_CHILD_SLOTS]
    if rulebase.counts[N_RULES] + n_new - 1 > max_rules:
        return False
    if n_nodes + n_new > capacity or slots + n_keep > rulebase.child_index.shape[0]:
        return False

    rulebase.alive[node] = 0
    rulebase.child_start[node] = slots
    rulebase.child_count[node] = n_keep
    for combo in range(n_combos):
        if not keep[combo]:
            continue
        twin = twins[combo]
        if twin >= 0:  # merge: same support, weights add, q is the weight-average
            total = rulebase.weight[twin] + factors[combo]
            share = factors[combo] / total
            for j in range(q.shape[1]):
                q[twin, j] += share * (q[node, j] - q[twin, j])
                learner.convergence[twin, j] *= 1.0 - share
            learner.raw_scores[twin] = 0.0
            rulebase.weight[twin] = total
            child = twin
        else:
            child = n_nodes
            n_nodes += 1
            rulebase.centre[child] = centres[combo]
            rulebase.width[child] = widths[combo]
            rulebase.weight[child] = factors[combo]
            rulebase.alive[child] = 1
            rulebase.child_count[child] = 0
            q[child] = q[node]
            learner.convergence[child] = 0.0
            learner.raw_scores[child] = 0.0
            learner.rule_stats[child] = 0.0
        rulebase.child_index[slots] = child
        slots += 1
    rulebase.counts[N_NODES] = n_nodes
    rulebase.counts[N_CHILD_SLOTS] = slots
    rulebase.counts[N_RULES] += n_new - 1
    return True


@numba.njit(cache=True)
def specialise(rulebase, learner, policy, mode, max_rules, n_splits, min_samples):
    """Algorithm 2, line 1: split up to n_splits highest-scoring rules; return how many."""
    done = 0
    blocked = np.zeros(rulebase.centre.shape[0], dtype=np.bool_)
    while done < n_splits and rulebase.counts[N_RULES] < max_rules:
        best = -1
        best_score = 0.0
        for i in range(rulebase.counts[N_NODES]):
            if rulebase.alive[i] != 1 or blocked[i]:
                continue
            score = expansion_score(learner, i, policy, min_samples)
            if score > best_score:
                best = i
                best_score = score
        if best < 0:
            break
        if split_rule(rulebase, learner, best, mode, max_rules):
            done += 1
        else:
            blocked[best] = True
    return done
