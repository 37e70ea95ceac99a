"""Expansion policies and specialisation (paper section IV, Algorithm 2).

The paper: at the start of each episode the rule its expansion policy ranks first (the
highest raw-score variance, eq. 7) is replaced by more specific rules covering its region,
until the rule budget is reached; it "envisaged" specialising after every update instead.
Everything else below is ours, and each piece is a setting of ``Growth`` so that the paper's
reading stays one choice among several:

- *when*: ``interval`` (splits only at the start of every k-th episode), ``each_step``
  (after every update, the paper's envisaged variant), ``margin`` (only when the best score
  stands out from the median score of the rules with evidence);
- *who may split*: a rule needs ``min_samples`` visits, and for the variance policy as many
  raw-score samples of its greedy action; with ``mature`` the greedy action must also have
  converged by eq. 9 and hold ``min_samples`` raw-score samples, whatever the policy (the
  samples only start once the rule and its neighbours converged: Algorithm 2, line 11);
- *how*: ``geometry`` and ``split_mode``: every dimension of the rule at once (``SPLIT_ALL``),
  or one: its coarsest (``SPLIT_WIDEST``), or the one along which the greedy action changes
  most across its support (``SPLIT_ACTION``: the share of activation voting for each candidate
  at the two ends of the support, compared; the coarsest on a tie), so a fuzzy split spends
  two rules where the policy switches instead of eight.

How children are made, and why (both geometries are ours: the paper's Figure 2 only shows a
region replaced by finer rules). Triangular rules, half-width w at centre c, split per chosen
dimension into three children of half-width w/2 at c - w/2, c and c + w/2:

- ``BSPLINE``: a triangular set is exactly 0.5*T(c - w/2) + T(c) + 0.5*T(c + w/2) (the
  refinement of a linear B-spline), so the children carry rule weights 0.5 on the sides and
  1 in the middle (multiplied per split dimension) and inherit the parent's q row: the sum of
  their activations equals the parent's at every point, so Q(x, j) for every j, V(x) and the
  greedy action are unchanged by a split.
- ``REPLACE`` (closer to Figure 2): the same children with the parent's weight (1 for every
  rule grown from the grid): they replace the parent over its support at full height, so
  they learn at the rate of a root rule instead of alpha * mu with mu <= 0.5. The value
  function is not preserved exactly: the children outweigh the coarse neighbours near them.

A child with exactly the support of an existing rule (the side child of a neighbour that was
split before) is merged into it: q becomes the weight-average (BSPLINE: weights add, so
Q(x, j) is kept exactly; REPLACE: the weight stays, q the plain average), its raw scores
restart and its convergence estimate shrinks by the merged share. A split therefore never
leaves two rules with the same support. Children whose centre lies outside the lattice are
dropped (they have no activation inside it). Crisp cells split into halves in both
geometries, which keeps every value. New children start with fresh statistics (no raw
scores, convergence 0, no visits), so a rule must settle before it can be split again.

Every function here allocates nothing (scratch space comes from the kernels' Workspace), so
``specialise`` can run inside the hot training loop when ``each_step`` is set.
"""

from __future__ import annotations

from collections import namedtuple

import numba
import numpy as np

from sb3_hfql.config import EXPANSION_POLICIES, SPLIT_GEOMETRIES, SPLIT_MODES
from sb3_hfql.learning.kernels import (
    DISAGREEMENT,
    RAW_N,
    RAW_SUM,
    RAW_SUM_SQ,
    REFUSED_AT,
    TD_ERROR,
    VISITS,
    greedy_index,
)
from sb3_hfql.rulebase.geometry import CRISP, N_CHILD_SLOTS, N_NODES, N_RULES
from sb3_hfql.rulebase.index import cell_of, rebuild_index
from sb3_hfql.rulebase.match import match_set

VARIANCE = EXPANSION_POLICIES["variance"]
TD_ERROR_POLICY = EXPANSION_POLICIES["td_error"]
DISAGREEMENT_POLICY = EXPANSION_POLICIES["disagreement"]
SPLIT_ALL, SPLIT_WIDEST = SPLIT_MODES["all"], SPLIT_MODES["widest"]

SPLIT_ACTION = SPLIT_MODES["action"]
BSPLINE, REPLACE = SPLIT_GEOMETRIES["bspline"], SPLIT_GEOMETRIES["replace"]

# Growth settings that do not change during a run (HFQL builds one from its arguments).
Growth = namedtuple(
    "Growth",
    [
        "policy",  # VARIANCE, TD_ERROR_POLICY or DISAGREEMENT_POLICY
        "split_mode",  # SPLIT_ALL, SPLIT_WIDEST or SPLIT_ACTION
        "geometry",  # BSPLINE or REPLACE
        "max_rules",  # the rule budget
        "n_splits",  # rules split per call of specialise
        "min_samples",  # visits (and raw-score samples) a rule needs before it may split
        "mature",  # also require the greedy action converged by eq. 9, with min_samples raw scores
        "converged_level",  # c[i, j] of eq. 9 at which q[i, j] counts as converged
        "margin",  # split only if the best score >= margin * the median score (0: always)
        "interval",  # splits only in episodes whose number is a multiple of this
        "each_step",  # specialise after every update, not only at the start of an episode
    ],
)


def make_growth(
    policy: str | int = "variance",
    split_mode: str | int = "all",
    geometry: str | int = "bspline",
    max_rules: int = 0,
    n_splits: int = 1,
    min_samples: float = 0.0,
    mature: bool = False,
    converged_level: float = 0.0,
    margin: float = 0.0,
    interval: int = 1,
    each_step: bool = False,
) -> Growth:
    """A Growth tuple; policy, split_mode and geometry by name or by their integer code."""

    def code(value, table):
        return table[value] if isinstance(value, str) else int(value)

    return Growth(
        code(policy, EXPANSION_POLICIES),
        code(split_mode, SPLIT_MODES),
        code(geometry, SPLIT_GEOMETRIES),
        int(max_rules),
        int(n_splits),
        float(min_samples),
        bool(mature),
        float(converged_level),
        float(margin),
        int(interval),
        bool(each_step),
    )


@numba.njit(cache=True, inline="always")
def growth_due(growth, episode):
    """Whether specialisation may run during (or at the start of) episode number ``episode``."""
    return episode % growth.interval == 0


@numba.njit(cache=True, inline="always")
def below_budget(rulebase, growth):
    """Whether specialise could split at all."""
    return growth.n_splits > 0 and rulebase.counts[N_RULES] < growth.max_rules


@numba.njit(cache=True, inline="always")
def may_split_matched(rulebase, learner, growth, ws):
    """Whether specialise_matched could split: the budget has room and a rule the update touched
    has the visits and is not waiting after a refusal. Checked inline in hot loops, where passing
    the rule base and the workspace to a call costs more than a training step."""
    if not below_budget(rulebase, growth):
        return False
    waiting = rulebase.counts[N_CHILD_SLOTS] + 1
    stats = learner.rule_stats
    for env in range(ws.m1_count.shape[0]):
        for n in range(ws.m1_count[env]):
            i = ws.m1_rules[env, n]
            if (
                rulebase.alive[i] == 1
                and stats[i, REFUSED_AT] != waiting
                and stats[i, VISITS] >= growth.min_samples
            ):
                return True
    return False


@numba.njit(cache=True)
def raw_score_sd(raw, i, j):
    """eq. 7: SD = sqrt((sum q^2 - (sum q)^2 / n) / n), clamped at 0 against round-off.

    With forgetting (``raw_score_window``) the sums are exponentially weighted and n is the
    sum of the weights: the same formula gives the weighted SD.
    """
    n = raw[i, j, RAW_N]
    if n < 1.0:
        return 0.0
    spread = (raw[i, j, RAW_SUM_SQ] - raw[i, j, RAW_SUM] ** 2 / n) / n
    return np.sqrt(max(spread, 0.0))


@numba.njit(cache=True)
def expansion_score(learner, i, growth):
    """Score of rule i under the growth's expansion policy; -1 when it has too little evidence."""
    stats = learner.rule_stats
    min_samples = growth.min_samples
    if stats[i, VISITS] < min_samples:
        return -1.0
    j = greedy_index(learner.q[i])  # the variance of a rule is that of its greedy action
    if growth.mature:
        if learner.convergence[i, j] < growth.converged_level:
            return -1.0
        if learner.raw_scores[i, j, RAW_N] < min_samples:
            return -1.0
    if growth.policy == VARIANCE:
        if learner.raw_scores[i, j, RAW_N] < min_samples:
            return -1.0
        return raw_score_sd(learner.raw_scores, i, j)
    if growth.policy == TD_ERROR_POLICY:
        return stats[i, TD_ERROR]
    return stats[i, DISAGREEMENT]


@numba.njit(cache=True)
def _split_dims(rulebase, learner, node, mode, ws, out):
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
    best_change = 0.0
    for k in range(d):  # the largest action change (SPLIT_ACTION), then the coarsest, then the lowest index
        if rulebase.width[node, k] < 2.0:
            continue
        change = _action_change(rulebase, learner, node, k, ws) if mode == SPLIT_ACTION else 0.0
        if (
            best < 0
            or change > best_change
            or (change == best_change and rulebase.width[node, k] > rulebase.width[node, best])
        ):
            best = k
            best_change = change
    if best >= 0:
        out[0] = best
        count = 1
    return count


@numba.njit(cache=True)
def _greedy_votes(rulebase, learner, ws, out):
    """At lattice point ws.probe_point: each candidate's share of the activation of the rules
    for which it is the greedy action."""
    ws.stamp_value[0] += 1
    count = match_set(
        ws.probe_point, rulebase, ws.stamp, ws.stamp_value[0], ws.stack, ws.probe_rules, ws.probe_mu
    )
    out[:] = 0.0
    total = 0.0
    for n in range(count):
        out[greedy_index(learner.q[ws.probe_rules[n]])] += ws.probe_mu[n]
        total += ws.probe_mu[n]
    if total > 0.0:
        out /= total


@numba.njit(cache=True)
def _action_change(rulebase, learner, node, k, ws):
    """How much the greedy action changes along dimension k across node's support: the
    total-variation distance (0 to 1) between the greedy votes at its two ends."""
    crisp = rulebase.kind == CRISP
    top = rulebase.lattice_high[k] - (0.5 if crisp else 0.0)
    ws.probe_point[:] = rulebase.centre[node]
    low_end = rulebase.centre[node, k] - rulebase.width[node, k] - (0.5 if crisp else 0.0)
    ws.probe_point[k] = min(max(low_end, 0.0), top)
    _greedy_votes(rulebase, learner, ws, ws.probe_votes[0])
    ws.probe_point[k] = min(max(rulebase.centre[node, k] + rulebase.width[node, k], 0.0), top)
    _greedy_votes(rulebase, learner, ws, ws.probe_votes[1])
    change = 0.0
    for j in range(ws.probe_votes.shape[1]):
        change += abs(ws.probe_votes[0, j] - ws.probe_votes[1, j])
    return 0.5 * change


@numba.njit(cache=True)
def find_twin(rulebase, centre, width):
    """The alive rule with exactly this support, or -1.

    Such a rule contains its centre, so the index cell holding the centre lists it; without a
    valid index every node is looked at.
    """
    if rulebase.index_valid[0] == 1:
        cell = cell_of(centre, rulebase)
        for e in range(rulebase.cell_start[cell], rulebase.cell_start[cell + 1]):
            node = rulebase.cell_rules[e]
            if _same_support(rulebase, node, centre, width):
                return node
        return -1
    for node in range(rulebase.counts[N_NODES]):
        if rulebase.alive[node] == 1 and _same_support(rulebase, node, centre, width):
            return node
    return -1


@numba.njit(cache=True, inline="always")
def _same_support(rulebase, node, centre, width):
    for k in range(centre.shape[0]):
        if rulebase.centre[node, k] != centre[k] or rulebase.width[node, k] != width[k]:
            return False
    return True


@numba.njit(cache=True)
def _plan_children(rulebase, node, dims, n_split, geometry, ws):
    """Centres, widths and weights of node's children in ws; returns (combos, kept, new rules)."""
    crisp = rulebase.kind == CRISP
    radix = 2 if crisp else 3
    n_combos = radix**n_split
    n_new = 0
    n_keep = 0
    for combo in range(n_combos):
        centre = ws.split_centre[combo]
        width = ws.split_width[combo]
        centre[:] = rulebase.centre[node]
        width[:] = rulebase.width[node]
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
            centre[k] = c
            width[k] = half
            if not crisp:
                if digit != 1 and geometry == BSPLINE:
                    factor *= 0.5
                if c < 0.0 or c > rulebase.lattice_high[k]:
                    inside = False
        ws.split_keep[combo] = 1 if inside else 0
        if not inside:
            continue
        n_keep += 1
        ws.split_factor[combo] = factor
        twin = find_twin(rulebase, centre, width) if not crisp else -1
        ws.split_twin[combo] = twin
        if twin < 0:
            n_new += 1
    return n_combos, n_keep, n_new


@numba.njit(cache=True)
def _merge_into(rulebase, learner, twin, parent, factor, geometry):
    """Fold a child of parent (weight factor) into the existing rule twin with its support."""
    q = learner.q
    if geometry == BSPLINE:  # weights add and q is the weight-average: Q(x, j) is unchanged
        total = rulebase.weight[twin] + factor
        share = factor / total
        rulebase.weight[twin] = total
    else:  # unit heights stay; the two estimates count alike
        share = 0.5
        rulebase.weight[twin] = max(rulebase.weight[twin], factor)
    for j in range(q.shape[1]):
        q[twin, j] += share * (q[parent, j] - q[twin, j])
        learner.convergence[twin, j] *= 1.0 - share
    learner.raw_scores[twin] = 0.0


@numba.njit(cache=True)
def _new_child(rulebase, learner, child, parent, centre, width, factor):
    rulebase.centre[child] = centre
    rulebase.width[child] = width
    rulebase.weight[child] = factor
    rulebase.alive[child] = 1
    rulebase.child_count[child] = 0
    learner.q[child] = learner.q[parent]
    learner.convergence[child] = 0.0
    learner.raw_scores[child] = 0.0
    learner.rule_stats[child] = 0.0


@numba.njit(cache=True)
def split_cost(rulebase, learner, node, growth, ws):
    """Rules a split of node would add (children made minus the parent), -1 if it cannot split."""
    if rulebase.alive[node] != 1:
        return -1
    n_split = _split_dims(rulebase, learner, node, growth.split_mode, ws, ws.split_dims)
    radix = 2 if rulebase.kind == CRISP else 3
    if n_split == 0 or radix**n_split > ws.split_keep.shape[0]:
        return -1
    _, _, n_new = _plan_children(rulebase, node, ws.split_dims, n_split, growth.geometry, ws)
    return n_new - 1


@numba.njit(cache=True)
def split_rule(rulebase, learner, node, growth, ws):
    """Replace rule ``node`` by its children; False (nothing changed) if it cannot be split."""
    if rulebase.alive[node] != 1:  # only rules split; an internal node already has children
        return False
    dims = ws.split_dims
    n_split = _split_dims(rulebase, learner, node, growth.split_mode, ws, dims)
    if n_split == 0:
        return False
    radix = 2 if rulebase.kind == CRISP else 3
    if radix**n_split > ws.split_keep.shape[0]:  # more children than the scratch space holds
        return False
    n_combos, n_keep, n_new = _plan_children(rulebase, node, dims, n_split, growth.geometry, ws)

    n_nodes = rulebase.counts[N_NODES]
    slots = rulebase.counts[N_CHILD_SLOTS]
    if rulebase.counts[N_RULES] + n_new - 1 > growth.max_rules:
        return False
    if n_nodes + n_new > rulebase.centre.shape[0] or slots + n_keep > rulebase.child_index.shape[0]:
        return False

    rulebase.alive[node] = 0
    rulebase.child_start[node] = slots
    rulebase.child_count[node] = n_keep
    for combo in range(n_combos):
        if ws.split_keep[combo] == 0:
            continue
        child = ws.split_twin[combo]
        if child >= 0:
            _merge_into(rulebase, learner, child, node, ws.split_factor[combo], growth.geometry)
        else:
            child = n_nodes
            n_nodes += 1
            _new_child(
                rulebase,
                learner,
                child,
                node,
                ws.split_centre[combo],
                ws.split_width[combo],
                ws.split_factor[combo],
            )
        rulebase.child_index[slots] = child
        slots += 1
    rulebase.counts[N_NODES] = n_nodes
    rulebase.counts[N_CHILD_SLOTS] = slots
    rulebase.counts[N_RULES] += n_new - 1
    rebuild_index(rulebase)
    return True


@numba.njit(cache=True)
def median_of(values, n):
    """The median of values[:n] (n >= 1), reordering them (insertion sort: n is a few hundred)."""
    for a in range(1, n):
        v = values[a]
        b = a - 1
        while b >= 0 and values[b] > v:
            values[b + 1] = values[b]
            b -= 1
        values[b + 1] = v
    if n % 2 == 1:
        return values[n // 2]
    return 0.5 * (values[n // 2 - 1] + values[n // 2])


@numba.njit(cache=True)
def _margin_allows(rulebase, learner, growth, ws, best_score):
    """Whether best_score stands out: at least growth.margin times the median score of the
    alive rules with evidence (always, when the margin is off)."""
    if growth.margin <= 0.0:
        return True
    n_scored = 0
    for i in range(rulebase.counts[N_NODES]):
        if rulebase.alive[i] == 1:
            score = expansion_score(learner, i, growth)
            if score >= 0.0:
                ws.split_scores[n_scored] = score
                n_scored += 1
    return best_score >= growth.margin * median_of(ws.split_scores, n_scored)


@numba.njit(cache=True)
def _consider(rulebase, learner, growth, i, best, best_score):
    """best and best_score after looking at rule i (alive, and not refused since the rule
    base last changed)."""
    if rulebase.alive[i] != 1 or learner.rule_stats[i, REFUSED_AT] == rulebase.counts[N_CHILD_SLOTS] + 1:
        return best, best_score
    score = expansion_score(learner, i, growth)
    if score > best_score or (score == best_score and best >= 0 and i < best):
        return i, score
    return best, best_score


@numba.njit(cache=True)
def _split_best(rulebase, learner, growth, ws, best, best_score):
    """Split best if the margin allows: 1 if split, 0 if refused (marked so), -1 to stop."""
    if best < 0 or not _margin_allows(rulebase, learner, growth, ws, best_score):
        return -1
    if split_rule(rulebase, learner, best, growth, ws):
        return 1
    # Refused (the budget, the lattice's depth or the capacity): not again while nothing changes.
    learner.rule_stats[best, REFUSED_AT] = rulebase.counts[N_CHILD_SLOTS] + 1
    return 0


@numba.njit(cache=True)
def specialise(rulebase, learner, growth, ws):
    """Algorithm 2, line 1: split up to growth.n_splits highest-scoring rules; return how many.

    Rules with a score of 0 never split; ties go to the lowest rule index.
    """
    return _specialise(rulebase, learner, growth, ws, np.bool_(False))


@numba.njit(cache=True)
def specialise_matched(rulebase, learner, growth, ws):
    """specialise after an update (the paper's envisaged variant), among the rules it updated.

    Only the rules of the match sets M1 in ws (every env's) gained evidence in that update, so
    only they are candidates; the margin still compares with the whole rule base's median.
    """
    return _specialise(rulebase, learner, growth, ws, np.bool_(True))


# Literal arguments are avoided here (np.bool_ flags, an np.int64 index): numba compiles a
# function once per literal type it sees, and _specialise with every split kernel below it
# costs ~15 s of compilation.
@numba.njit(cache=True)
def _specialise(rulebase, learner, growth, ws, matched_only):
    done = 0
    if not below_budget(rulebase, growth):
        return done
    while done < growth.n_splits and rulebase.counts[N_RULES] < growth.max_rules:
        best = np.int64(-1)  # not a literal: see above
        best_score = 0.0
        if matched_only:
            for env in range(ws.m1_count.shape[0]):
                for n in range(ws.m1_count[env]):
                    i = ws.m1_rules[env, n]
                    best, best_score = _consider(rulebase, learner, growth, i, best, best_score)
        else:
            for i in range(rulebase.counts[N_NODES]):
                best, best_score = _consider(rulebase, learner, growth, i, best, best_score)
        outcome = _split_best(rulebase, learner, growth, ws, best, best_score)
        if outcome < 0:
            break
        done += outcome
    return done
