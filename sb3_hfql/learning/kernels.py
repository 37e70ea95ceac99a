"""The learning math of (Hierarchical) Fuzzy Q-Learning, once, as numba kernels.

``HFQL.learn`` (through ``act_batch`` / ``update_batch``) and the batched engine both call
``act_one`` and ``update_one``; specialisation lives in ``rulebase.expansion``. Equation
numbers refer to Waldock, Carse & Melhuish (2005).

Per-rule arrays (capacity rows, J candidate actions):
- ``q[i, j]``: the rule-action values;
- ``raw_scores[i, j, :]``: n, sum q_t, sum q_t**2 of eq. 7, gathered once converged;
- ``convergence[i, j]``: the estimate c[i, j] of eq. 9;
- ``rule_stats[i, :]``: visits, activation mass, EMA of |TD error|, EMA of policy
  disagreement (the inputs of the other expansion policies), and the rule base's child-slot
  count + 1 when a split of the rule was last refused (0: never), so a refused rule is not
  tried again until some other split changes the rule base.
"""

from __future__ import annotations

from collections import namedtuple
from typing import Any

import numba
import numpy as np

from sb3_hfql.rulebase.match import match_set, to_lattice

# Columns of rule_stats.
VISITS, ACTIVATION, TD_ERROR, DISAGREEMENT, REFUSED_AT = 0, 1, 2, 3, 4
N_RULE_STATS = 5
# Columns of raw_scores.
RAW_N, RAW_SUM, RAW_SUM_SQ = 0, 1, 2
# Traces below this fraction of an activation are dropped.
TRACE_FLOOR = 1e-4

# Options of the hot entry points. They allocate nothing, and numba's reference counting of
# the arrays inside the rule-base tuples costs ~5x their arithmetic in the match-set loops
# (measured: 226 ns against 44 ns per match set), so they are compiled without it; the
# functions below them are inlined into them.
HOT: dict[str, Any] = {"cache": True, "_nrt": False}

Learner = namedtuple("Learner", ["q", "raw_scores", "convergence", "rule_stats", "rng"])

# Scalars that do not change during a run. discrete: 1 when the action space is Discrete;
# replacing_traces: replacing rather than accumulating eligibility traces; raw_score_decay:
# the weight the raw scores of eq. 7 keep per new sample (1: the paper's, no forgetting);
# step_size_decay: kappa of the per-rule step size alpha / n_i**kappa, n_i the rule's visits
# counting this one (0: the paper's one alpha for every rule); exploration_visits: c of the
# per-rule exploration max(epsilon, c / (c + n_i)) (0: the paper's epsilon only). The last two
# are ours (issue 18's learner levers), not the paper's, as is replay_steps: the transitions
# replayed from the Replay buffer after each new one (0: no replay).
Settings = namedtuple(
    "Settings",
    [
        "gamma",
        "trace_decay",
        "converged_level",
        "discrete",
        "disagreement_scale",
        "replacing_traces",
        "raw_score_decay",
        "step_size_decay",
        "exploration_visits",
        "replay_steps",
    ],
)

# Experience replay through the rule base (ours): a ring of the last transitions, each stored
# as its observations, the global action taken (Discrete: its index), reward and terminal flag.
# cursor: (2,) int64, the next slot and the number of slots filled.
Replay = namedtuple("Replay", ["obs", "next_obs", "action", "reward", "terminated", "cursor"])

# Children a split can make at most when every dimension splits at once (3 per triangular
# dimension); past this many dimensions only one-dimension-at-a-time splits fit the scratch.
MAX_SPLIT_ALL_DIMS = 8

# Scratch space for n_envs parallel episodes (leading axis) plus shared search buffers.
Workspace = namedtuple(
    "Workspace",
    [
        "t",  # (d,) lattice point
        "stamp",  # (capacity,) int64 visit marks of match_set
        "stamp_value",  # (1,) int64
        "stack",  # (stack size,) int64
        "m1_rules",  # (n_envs, capacity) match set of the current observation
        "m1_mu",  # (n_envs, capacity) normalised activations
        "m1_action",  # (n_envs, capacity) action chosen by each rule
        "m1_count",  # (n_envs,)
        "m2_rules",  # (n_envs, capacity) match set of the next observation
        "m2_mu",  # (n_envs, capacity)
        "m2_count",  # (n_envs,)
        "scratch",  # (max(J, action_dim, 8),) per-call scratch values
        "trace",  # (n_envs, capacity, J) eligibility traces (only if trace_decay > 0)
        "trace_rules",  # (n_envs, capacity) rules holding a trace
        "trace_count",  # (n_envs,)
        # scratch of specialise / split_rule (rulebase.expansion), which allocate nothing:
        "split_dims",  # (d,) int64 dimensions a split halves
        "split_centre",  # (children, d) lattice centres of the children
        "split_width",  # (children, d)
        "split_factor",  # (children,) rule weights of the children
        "split_twin",  # (children,) int64 existing rule with the child's support, or -1
        "split_keep",  # (children,) int64 1 if the child lies inside the lattice
        "split_scores",  # (capacity,) scores of the rules with evidence (for the median)
        "probe_point",  # (d,) a lattice point where split_dims="action" reads the greedy actions
        "probe_rules",  # (capacity,) int64 its match set (m1/m2 stay untouched for reuse_next_match_set)
        "probe_mu",  # (capacity,)
        "probe_votes",  # (2, J) share of the activation voting for each candidate, at two probes
        "replay_rules",  # (2, capacity) int64 match sets of a replayed transition's x and y
        "replay_mu",  # (2, capacity)
        "replay_action",  # (capacity,) int64 candidate credited to each rule of the replayed x
    ],
)

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31, _S11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)


@numba.njit(cache=True, inline="always")
def next_uniform(rng):
    """splitmix64: a uniform float in [0, 1) from a one-element uint64 state."""
    z = rng[0] + _GOLDEN
    rng[0] = z
    z = (z ^ (z >> _S30)) * _MIX1
    z = (z ^ (z >> _S27)) * _MIX2
    z = z ^ (z >> _S31)
    return (z >> _S11) * (1.0 / 9007199254740992.0)


def compiled(dispatcher, *example_args):
    """The compiled overload of a kernel for these argument types, callable without dispatch.

    Numba's dispatcher types every array inside the rule-base tuples on each call (~20 us);
    the overload it resolves to costs ~0.4 us. Callers must pass arguments of exactly these
    types (dtype, dimensions, layout) on every call.
    """
    return dispatcher.compile(tuple(numba.typeof(arg) for arg in example_args))


def seed_state(seed: int) -> np.ndarray:
    """A splitmix64 state for a seed (None is not accepted: callers draw one first)."""
    mixed = np.random.SeedSequence(int(seed)).generate_state(1, dtype=np.uint64)
    return mixed.astype(np.uint64)


@numba.njit(cache=True, inline="always")
def greedy_index(row):
    best = 0
    for j in range(1, row.shape[0]):
        if row[j] > row[best]:
            best = j
    return best


@numba.njit(cache=True, inline="always")
def find_match_set(observation, rulebase, ws, out_rules, out_mu):
    """Match set of one observation with normalised activations mu_i / sum mu (eq. 3-6)."""
    to_lattice(observation, rulebase, ws.t)
    ws.stamp_value[0] += 1
    count = match_set(ws.t, rulebase, ws.stamp, ws.stamp_value[0], ws.stack, out_rules, out_mu)
    total = 0.0
    for n in range(count):
        total += out_mu[n]
    if total <= 0.0:
        # No rule covers the point. Grown rule bases always cover the space, but validation does
        # not prove coverage (rulebase.validate): a crafted file acts on an empty match set.
        return 0
    scale = 1.0 / total
    for n in range(count):
        out_mu[n] *= scale
    return count


@numba.njit(cache=True, inline="always")
def blended_values(q, rules, mu, count, out):
    """Q(x, j) = sum_i mu_i q[i, j] / sum_i mu_i for every candidate j."""
    out[:] = 0.0
    for n in range(count):
        for j in range(q.shape[1]):
            out[j] += mu[n] * q[rules[n], j]


@numba.njit(cache=True, inline="always")
def state_value(q, rules, mu, count, discrete):
    """V(y): eq. 5 for blended actions; max_j Q(y, j) when the action is one global choice."""
    if discrete:
        best = -np.inf
        for j in range(q.shape[1]):
            s = 0.0
            for n in range(count):
                s += mu[n] * q[rules[n], j]
            best = max(best, s)
        return best
    v = 0.0
    for n in range(count):
        i = rules[n]
        v += mu[n] * q[i, greedy_index(q[i])]
    return v


@numba.njit(cache=True, inline="always")
def exploration_rate(epsilon, visit_scale, visits):
    """epsilon, or more for a rule seen few times: max(epsilon, c / (c + n)) with c = visit_scale."""
    if visit_scale > 0.0:
        return max(epsilon, visit_scale / (visit_scale + visits))
    return epsilon


@numba.njit(cache=True, inline="always")
def choose_actions(
    rules, mu, chosen, count, learner, ws, epsilon, visit_scale, centres, discrete, action_out
):
    """The exploration/exploitation policy and the global action for a match set.

    Box actions: each active rule picks its own candidate epsilon-greedily and the global
    action is their centre of sums (eq. 3). Discrete actions: one global epsilon-greedy
    choice over the blended values Q(x, j), which every active rule takes. With
    visit_scale > 0 a rule explores with probability exploration_rate(epsilon, visit_scale, n_i)
    (for Discrete actions: n the match set's activation-weighted visits).
    """
    q = learner.q
    n_actions = q.shape[1]
    stats = learner.rule_stats
    if discrete:
        explore = epsilon
        if visit_scale > 0.0:
            visits = 0.0
            for n in range(count):
                visits += mu[n] * stats[rules[n], VISITS]
            explore = exploration_rate(epsilon, visit_scale, visits)
        if explore > 0.0 and next_uniform(learner.rng) < explore:
            j = min(int(next_uniform(learner.rng) * n_actions), n_actions - 1)
        else:
            values = ws.scratch[:n_actions]
            blended_values(q, rules, mu, count, values)
            j = greedy_index(values)
        for n in range(count):
            chosen[n] = j
        action_out[0] = j
        return
    action_out[:] = 0.0
    for n in range(count):
        i = rules[n]
        explore = exploration_rate(epsilon, visit_scale, stats[i, VISITS])
        if explore > 0.0 and next_uniform(learner.rng) < explore:
            j = min(int(next_uniform(learner.rng) * n_actions), n_actions - 1)
        else:
            j = greedy_index(q[i])
        chosen[n] = j
        for k in range(action_out.shape[0]):
            action_out[k] += mu[n] * centres[j, k]
    # The normalised mu can sum to 1 + 1 ulp: keep the blend inside the candidates' range.
    for k in range(action_out.shape[0]):
        low, high = centres[0, k], centres[0, k]
        for j in range(1, n_actions):
            low = min(low, centres[j, k])
            high = max(high, centres[j, k])
        action_out[k] = min(max(action_out[k], low), high)


@numba.njit(cache=True, inline="always")
def choose_for_match_set(learner, ws, env, count, epsilon, visit_scale, centres, discrete, action_out):
    """choose_actions for the match set M1 of env, which holds count rules."""
    ws.m1_count[env] = count
    choose_actions(
        ws.m1_rules[env],
        ws.m1_mu[env],
        ws.m1_action[env],
        count,
        learner,
        ws,
        epsilon,
        visit_scale,
        centres,
        discrete,
        action_out,
    )


@numba.njit(cache=True, inline="always")
def reuse_next_match_set(ws, env):
    """Copy the match set M2 that update_one found for the next observation into M1; returns
    its size. Gives exactly find_match_set's result while the rule base is unchanged since the
    update (no split in between)."""
    count = ws.m2_count[env]
    for n in range(count):
        ws.m1_rules[env, n] = ws.m2_rules[env, n]
        ws.m1_mu[env, n] = ws.m2_mu[env, n]
    return count


@numba.njit(cache=True, inline="always")
def act_one(observation, rulebase, learner, ws, env, epsilon, visit_scale, centres, discrete, action_out):
    """Match set of an observation, then choose_actions: the start of one learning step."""
    count = find_match_set(observation, rulebase, ws, ws.m1_rules[env], ws.m1_mu[env])
    choose_for_match_set(learner, ws, env, count, epsilon, visit_scale, centres, discrete, action_out)


@numba.njit(cache=True, inline="always")
def greedy_blend(q, rules, mu, count, centres, out):
    """The global action if every rule of the match set acted greedily."""
    out[:] = 0.0
    for n in range(count):
        g = greedy_index(q[rules[n]])
        for k in range(centres.shape[1]):
            out[k] += mu[n] * centres[g, k]


@numba.njit(cache=True, inline="always")
def _value_and_greedy_blend(q, rules, mu, count, centres, out):
    """state_value (eq. 5) and greedy_blend of one match set in one pass; returns V."""
    out[:] = 0.0
    v = 0.0
    for n in range(count):
        i = rules[n]
        g = greedy_index(q[i])
        v += mu[n] * q[i, g]
        for k in range(centres.shape[1]):
            out[k] += mu[n] * centres[g, k]
    return v


@numba.njit(cache=True, inline="always")
def update_one(
    next_observation, reward, terminated, done, rulebase, learner, ws, env, alpha, settings, centres
):
    """One Fuzzy Q-Learning step for the transition that act_one started; returns dQ.

    Implements eq. 4-7 and 9 and the statistics gate of Algorithm 2. No bootstrap when the
    episode terminated; ``next_observation`` must be the true last observation on truncation.
    """
    q = learner.q
    rules = ws.m1_rules[env]
    mu = ws.m1_mu[env]
    chosen = ws.m1_action[env]
    count = ws.m1_count[env]
    rules2 = ws.m2_rules[env]
    mu2 = ws.m2_mu[env]
    discrete = settings.discrete

    q_sa = 0.0  # eq. 4
    for n in range(count):
        q_sa += mu[n] * q[rules[n], chosen[n]]
    count2 = find_match_set(next_observation, rulebase, ws, rules2, mu2)
    ws.m2_count[env] = count2

    # Inputs of the other expansion policies, on the values before this update. Disagreement
    # between neighbours: how far a rule's greedy action is from the greedy action of the
    # match set the system moves into (high along the policy's switching boundaries).
    stats = learner.rule_stats
    reference = ws.scratch[: max(q.shape[1], centres.shape[1])]
    if discrete:
        blended_values(q, rules2, mu2, count2, reference[: q.shape[1]])
        best = greedy_index(reference[: q.shape[1]])
        value = reference[best]  # max_j Q(y, j)
    else:
        best = 0
        value = _value_and_greedy_blend(q, rules2, mu2, count2, centres, reference[: centres.shape[1]])
    bootstrap = 0.0 if terminated else value
    delta = reward + settings.gamma * bootstrap - q_sa
    for n in range(count):
        i = rules[n]
        rate = alpha * mu[n]
        g = greedy_index(q[i])
        if discrete:
            disagreement = 0.0 if g == best else 1.0
        else:
            disagreement = 0.0
            for k in range(centres.shape[1]):
                disagreement += abs(centres[g, k] - reference[k])
            disagreement /= settings.disagreement_scale
        stats[i, VISITS] += 1.0
        stats[i, ACTIVATION] += mu[n]
        stats[i, TD_ERROR] += rate * (abs(delta) - stats[i, TD_ERROR])
        stats[i, DISAGREEMENT] += rate * (disagreement - stats[i, DISAGREEMENT])

    kappa = settings.step_size_decay
    if settings.trace_decay > 0.0:
        _trace_update(
            q,
            ws,
            env,
            rules,
            mu,
            chosen,
            count,
            alpha * delta,
            settings.trace_decay,
            settings.replacing_traces,
            done,
            stats,
            kappa,
        )
    else:
        for n in range(count):  # eq. 6; kappa > 0: per-rule step sizes alpha / n_i**kappa (ours)
            i = rules[n]
            rate = alpha * mu[n]
            if kappa > 0.0:
                rate *= stats[i, VISITS] ** -kappa
            q[i, chosen[n]] += rate * delta

    # eq. 9, with Qmax = 1 / (1 - gamma); converged once c >= converged_level.
    q_max = 1.0 / (1.0 - settings.gamma)
    conv = learner.convergence
    settled = True
    for n in range(count):
        i = rules[n]
        j = chosen[n]
        conv[i, j] += alpha * mu[n] * (q_max - conv[i, j])
        if conv[i, j] < settings.converged_level:
            settled = False
    if settled:
        for n in range(count2):
            i = rules2[n]
            if conv[i, greedy_index(q[i])] < settings.converged_level:
                settled = False
                break
    if settled:  # eq. 7's raw scores, only once M1 and M2 have converged (Algorithm 2)
        raw = learner.raw_scores
        keep = settings.raw_score_decay  # 1.0: the paper's plain sums (and bit for bit the same)
        for n in range(count):
            i = rules[n]
            j = chosen[n]
            value = q[i, j]
            raw[i, j, RAW_N] = keep * raw[i, j, RAW_N] + 1.0
            raw[i, j, RAW_SUM] = keep * raw[i, j, RAW_SUM] + value
            raw[i, j, RAW_SUM_SQ] = keep * raw[i, j, RAW_SUM_SQ] + value * value
    return delta


@numba.njit(cache=True, inline="always")
def _trace_update(q, ws, env, rules, mu, chosen, count, step, decay, replacing, done, stats, kappa):
    """FQL(lambda) (Glorennec & Jouffe) over a sparse list of rules.

    With per-rule step sizes (kappa > 0) a rule's trace grows by its activation times
    n_i**-kappa, so the rule's share of each later step is scaled as in the one-step update.

    Accumulating traces add a rule's activation to its chosen action's trace. Replacing traces
    (Singh & Sutton, 1996) set it to max(trace, activation) and clear the rule's other actions:
    a crisp rule the system stays in for many steps then keeps a trace of at most 1, where an
    accumulating one grows towards 1 / (1 - gamma lambda) and overshoots.
    """
    trace = ws.trace[env]
    listed = ws.trace_rules[env]
    n_listed = ws.trace_count[env]
    for n in range(count):
        i = rules[n]
        weight = mu[n] * stats[i, VISITS] ** -kappa if kappa > 0.0 else mu[n]
        fresh = True
        for j in range(trace.shape[1]):
            if trace[i, j] != 0.0:
                fresh = False
        if fresh:
            listed[n_listed] = i
            n_listed += 1
        if replacing:
            for j in range(trace.shape[1]):
                if j != chosen[n]:
                    trace[i, j] = 0.0
            trace[i, chosen[n]] = max(trace[i, chosen[n]], weight)
        else:
            trace[i, chosen[n]] += weight
    kept = 0
    for m in range(n_listed):
        i = listed[m]
        largest = 0.0
        for j in range(trace.shape[1]):
            q[i, j] += step * trace[i, j]
            trace[i, j] *= decay
            largest = max(largest, trace[i, j])
        if done or largest < TRACE_FLOOR:
            trace[i, :] = 0.0
        else:
            listed[kept] = i
            kept += 1
    ws.trace_count[env] = kept


@numba.njit(**HOT)
def act_batch(
    observations, rulebase, learner, ws, epsilon, visit_scale, centres, discrete, reuse, one_slot, actions
):
    """act_one for every observation of a batch, in order; where reuse[row] is set, the match
    set update_one found for that env's observation instead of a new search.

    Training: row i is env i and uses the workspace's slot i. ``one_slot``: every row uses slot
    0 (predict, whose workspace has one slot and whose batch may be of any size); reuse must be
    all False then. Both uses share this one compiled kernel, and it has one choose_for_match_set
    call site: each inlined call costs seconds of compilation.
    """
    for row in range(observations.shape[0]):
        env = 0 if one_slot else row
        if reuse[row]:
            count = reuse_next_match_set(ws, env)
        else:
            count = find_match_set(observations[row], rulebase, ws, ws.m1_rules[env], ws.m1_mu[env])
        choose_for_match_set(learner, ws, env, count, epsilon, visit_scale, centres, discrete, actions[row])


@numba.njit(**HOT)
def update_batch(
    observations,
    actions,
    next_observations,
    rewards,
    terminated,
    dones,
    rulebase,
    learner,
    ws,
    alpha,
    settings,
    centres,
    clipped,
    replay,
):
    """update_one for every env, each followed by remember_and_replay of its transition
    (observations -> actions -> next_observations) unless replay is None; returns the sum of
    |dQ|, or -1 (nothing updated) if an input is not finite.

    ``clipped[0]`` counts the next observations with a component outside the rule base's bounds
    (to_lattice clips them onto the edge rules): HFQL logs the share and warns when it persists.
    The last observation of a terminated episode is not counted: no update reads its value.
    """
    for env in range(next_observations.shape[0]):
        if not np.isfinite(rewards[env]):
            return -1.0
        outside = False
        for k in range(next_observations.shape[1]):
            value = next_observations[env, k]
            if not np.isfinite(value):
                return -1.0
            if value < rulebase.obs_low[k] or value > rulebase.obs_high[k]:
                outside = True
        if outside and not terminated[env]:
            clipped[0] += 1
    total = 0.0
    for env in range(next_observations.shape[0]):
        delta = update_one(
            next_observations[env],
            rewards[env],
            terminated[env],
            dones[env],
            rulebase,
            learner,
            ws,
            env,
            alpha,
            settings,
            centres,
        )
        total += abs(delta)
        if replay is not None:  # None (replay off): numba drops the branch and never compiles it
            remember_and_replay(
                replay,
                observations[env],
                actions[env],
                rewards[env],
                next_observations[env],
                terminated[env],
                rulebase,
                learner,
                ws,
                alpha,
                settings,
                centres,
            )
    return total


@numba.njit(cache=True)
def make_workspace(n_envs, n_dims, capacity, child_capacity, n_actions, traces):
    """Allocate the scratch arrays the kernels need for n_envs parallel episodes."""
    trace_envs = n_envs if traces else 1
    trace_capacity = capacity if traces else 1
    children = 3**n_dims if n_dims <= MAX_SPLIT_ALL_DIMS else 3
    return Workspace(
        np.zeros(n_dims),
        np.zeros(capacity, dtype=np.int64),
        np.zeros(1, dtype=np.int64),
        np.zeros(child_capacity + 1, dtype=np.int64),
        np.zeros((n_envs, capacity), dtype=np.int64),
        np.zeros((n_envs, capacity)),
        np.zeros((n_envs, capacity), dtype=np.int64),
        np.zeros(n_envs, dtype=np.int64),
        np.zeros((n_envs, capacity), dtype=np.int64),
        np.zeros((n_envs, capacity)),
        np.zeros(n_envs, dtype=np.int64),
        np.zeros(max(n_actions, 8)),
        np.zeros((trace_envs, trace_capacity, n_actions)),
        np.zeros((trace_envs, trace_capacity), dtype=np.int64),
        np.zeros(n_envs, dtype=np.int64),
        np.zeros(n_dims, dtype=np.int64),
        np.zeros((children, n_dims)),
        np.zeros((children, n_dims)),
        np.zeros(children),
        np.zeros(children, dtype=np.int64),
        np.zeros(children, dtype=np.int64),
        np.zeros(capacity),
        np.zeros(n_dims),
        np.zeros(capacity, dtype=np.int64),
        np.zeros(capacity),
        np.zeros((2, n_actions)),
        np.zeros((2, capacity), dtype=np.int64),
        np.zeros((2, capacity)),
        np.zeros(capacity, dtype=np.int64),
    )


def clear_traces(ws) -> None:
    """Forget every eligibility trace of ``ws``: the episodes that follow are new ones (an env reset
    at the start of ``learn``), so no earlier transition shares their credit."""
    ws.trace[...] = 0.0
    ws.trace_count[...] = 0


def replay_bytes(size: int, n_dims: int, action_width: int) -> int:
    """The bytes make_replay allocates for a buffer of ``size`` transitions."""
    return 8 * (max(size, 1) * (2 * n_dims + action_width + 2) + 2)


@numba.njit(cache=True)
def make_replay(size, n_dims, action_width):
    """An empty Replay buffer of ``size`` transitions (one unused slot when size is 0: replay off)."""
    n = max(size, 1)
    return Replay(
        np.zeros((n, n_dims)),
        np.zeros((n, n_dims)),
        np.zeros((n, action_width)),
        np.zeros(n),
        np.zeros(n),
        np.zeros(2, dtype=np.int64),
    )


@numba.njit(**HOT)
def _replay_one(replay, k, rulebase, learner, ws, alpha, settings, centres):
    """A one-step FQL update (eq. 4-6) of stored transition k on the rule base as it is now.

    Every rule of x's match set is credited with the candidate taken: the stored index for
    Discrete actions, else the candidate nearest the global action (exact for crisp rules; for
    fuzzy ones the rules' own choices are not stored). No traces, and neither the visit counts
    nor the statistics of eq. 7-9 move: a replay is not new evidence for growth.
    """
    q = learner.q
    stats = learner.rule_stats
    rules, mu = ws.replay_rules[0], ws.replay_mu[0]
    rules2, mu2 = ws.replay_rules[1], ws.replay_mu[1]
    chosen = ws.replay_action
    count = find_match_set(replay.obs[k], rulebase, ws, rules, mu)
    if count == 0:
        return
    n_actions = q.shape[1]
    if settings.discrete:
        j = min(max(int(replay.action[k, 0]), 0), n_actions - 1)
    else:
        j = 0
        best = np.inf
        for c in range(n_actions):
            distance = 0.0
            for d in range(centres.shape[1]):
                distance += (centres[c, d] - replay.action[k, d]) ** 2
            if distance < best:
                best = distance
                j = c
    q_sa = 0.0
    for n in range(count):
        chosen[n] = j
        q_sa += mu[n] * q[rules[n], j]
    count2 = find_match_set(replay.next_obs[k], rulebase, ws, rules2, mu2)
    bootstrap = 0.0
    if replay.terminated[k] == 0.0 and count2 > 0:
        bootstrap = state_value(q, rules2, mu2, count2, settings.discrete)
    delta = replay.reward[k] + settings.gamma * bootstrap - q_sa
    kappa = settings.step_size_decay
    for n in range(count):
        i = rules[n]
        step = alpha * mu[n] * delta
        if kappa > 0.0:
            step *= max(stats[i, VISITS], 1.0) ** -kappa
        q[i, chosen[n]] += step


@numba.njit(**HOT)
def remember_and_replay(
    replay,
    observation,
    action,
    reward,
    next_observation,
    terminated,
    rulebase,
    learner,
    ws,
    alpha,
    settings,
    centres,
):
    """Store one transition in the ring, then replay settings.replay_steps transitions drawn
    uniformly from it (the new one included); nothing when replay_steps is 0."""
    steps = settings.replay_steps
    if steps == 0:
        return
    n = replay.obs.shape[0]
    slot = replay.cursor[0]
    for d in range(observation.shape[0]):  # element by element: update_batch runs without NRT
        replay.obs[slot, d] = observation[d]
        replay.next_obs[slot, d] = next_observation[d]
    for d in range(action.shape[0]):
        replay.action[slot, d] = action[d]
    replay.reward[slot] = reward
    replay.terminated[slot] = 1.0 if terminated else 0.0
    replay.cursor[0] = (slot + 1) % n
    replay.cursor[1] = min(replay.cursor[1] + 1, n)
    filled = replay.cursor[1]
    for _ in range(steps):
        k = min(int(next_uniform(learner.rng) * filled), filled - 1)
        _replay_one(replay, k, rulebase, learner, ws, alpha, settings, centres)
