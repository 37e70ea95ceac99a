"""Each numba kernel against a slow, obvious numpy reference written here.

The references follow the paper's equations (Waldock, Carse & Melhuish 2005) as DESIGN.md
reads them: eq. 3 (centre of sums), 4 (Q of the inferred action), 5 (V), 6 (the update),
7 (raw-score SD), 9 (convergence), plus FQL(lambda) traces, splitmix64 and specialisation.
"""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium import spaces
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sb3_hfql.learning.expansion import (
    DISAGREEMENT_POLICY,
    SPLIT_ACTION,
    SPLIT_ALL,
    SPLIT_WIDEST,
    TD_ERROR_POLICY,
    VARIANCE,
    expansion_score,
    make_growth,
    raw_score_sd,
    specialise,
    split_rule,
)
from sb3_hfql.learning.kernels import (
    ACTIVATION,
    DISAGREEMENT,
    N_RULE_STATS,
    RAW_N,
    RAW_SUM,
    RAW_SUM_SQ,
    REFUSED_AT,
    TD_ERROR,
    TRACE_FLOOR,
    VISITS,
    Learner,
    Settings,
    act_one,
    blended_values,
    greedy_index,
    make_workspace,
    next_uniform,
    seed_state,
    state_value,
    update_one,
)
from sb3_hfql.policies import FuzzyQPolicy
from sb3_hfql.rulebase.geometry import (
    N_CHILD_SLOTS,
    N_NODES,
    N_RULES,
    RuleBaseLayout,
    initial_arrays,
)
from sb3_hfql.rulebase.index import make_rulebase
from sb3_hfql.rulebase.match import memberships_reference
from tests.growing import split_picked_rule

FAST = settings(deadline=None, max_examples=60, suppress_health_check=[HealthCheck.too_slow])

MASK64 = 2**64 - 1

# --- slow, obvious references ------------------------------------------------------------------


class SplitMix64:
    """splitmix64 on Python integers (Steele, Lea & Flood 2014)."""

    def __init__(self, state: int):
        self.state = int(state)

    def uniform(self) -> float:
        self.state = (self.state + 0x9E3779B97F4A7C15) & MASK64
        z = self.state
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK64
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK64
        z ^= z >> 31
        return (z >> 11) / 2.0**53


def reference_blended(q, weights):
    """Q(x, j) = sum_i mu_i q[i, j] / sum_i mu_i, for dense normalised weights."""
    return weights @ q[: weights.shape[0]]


def reference_value(q, weights, discrete):
    """eq. 5: V = sum_i mu_i max_j q[i, j]; a global Discrete choice: max_j Q(y, j)."""
    q = q[: weights.shape[0]]
    return float((weights @ q).max()) if discrete else float(weights @ q.max(axis=1))


def reference_choices(q, rules, weights, epsilon, rng: SplitMix64, centres, discrete):
    """Each rule's epsilon-greedy action (Box, eq. 3) or one global choice (Discrete)."""
    n_actions = q.shape[1]

    def explore():
        return epsilon > 0.0 and rng.uniform() < epsilon

    def random_action():
        return min(int(rng.uniform() * n_actions), n_actions - 1)

    if discrete:
        blended = sum(w * q[i] for i, w in zip(rules, weights, strict=True))
        j = random_action() if explore() else int(np.argmax(blended))
        return [j] * len(rules), np.array([float(j)])
    chosen = [random_action() if explore() else int(np.argmax(q[i])) for i in rules]
    action = sum(w * centres[j] for w, j in zip(weights, chosen, strict=True))
    return chosen, np.asarray(action, dtype=np.float64)


def normalised(x, rulebase):
    mu = memberships_reference(x, rulebase)
    return mu / mu.sum()


def reference_step(q, conv, stats, raw, wx, chosen, wy, reward, terminated, alpha, s: Settings, centres):
    """One FQL step, eq. 4-7 and 9, on dense arrays; returns dQ. Updates the arrays in place."""
    active = np.flatnonzero(wx > 0)
    n = wx.shape[0]
    q_sa = sum(wx[i] * q[i, chosen[i]] for i in active)  # eq. 4
    bootstrap = 0.0 if terminated else reference_value(q, wy, s.discrete)
    delta = reward + s.gamma * bootstrap - q_sa
    greedy = np.argmax(q[:n], axis=1)
    # disagreement with the neighbours the system moves into: the next state's match set
    blended_greedy = wy @ centres[greedy]
    best = int(np.argmax(reference_blended(q, wy)))
    for i in active:
        if s.discrete:
            disagreement = 0.0 if greedy[i] == best else 1.0
        else:
            disagreement = np.abs(centres[greedy[i]] - blended_greedy).sum() / s.disagreement_scale
        stats[i, VISITS] += 1.0
        stats[i, ACTIVATION] += wx[i]
        stats[i, TD_ERROR] += alpha * wx[i] * (abs(delta) - stats[i, TD_ERROR])
        stats[i, DISAGREEMENT] += alpha * wx[i] * (disagreement - stats[i, DISAGREEMENT])
    for i in active:  # eq. 6
        q[i, chosen[i]] += alpha * wx[i] * delta
    q_max = 1.0 / (1.0 - s.gamma)
    for i in active:  # eq. 9
        conv[i, chosen[i]] += alpha * wx[i] * (q_max - conv[i, chosen[i]])
    settled = all(conv[i, chosen[i]] >= s.converged_level for i in active) and all(
        conv[i, np.argmax(q[i])] >= s.converged_level for i in np.flatnonzero(wy > 0)
    )
    if settled:
        for i in active:
            raw[i, chosen[i]] += [1.0, q[i, chosen[i]], q[i, chosen[i]] ** 2]
    return delta


def reference_score(learner, i, growth):
    """The expansion score of rule i: -1 without enough evidence (or, with maturity, unconverged)."""
    stats = learner.rule_stats
    if stats[i, VISITS] < growth.min_samples:
        return -1.0
    j = int(np.argmax(learner.q[i]))
    n = learner.raw_scores[i, j, RAW_N]
    if growth.mature and (learner.convergence[i, j] < growth.converged_level or n < growth.min_samples):
        return -1.0
    if growth.policy == VARIANCE:
        if n < growth.min_samples:
            return -1.0
        if n < 1:
            return 0.0
        total, squares = learner.raw_scores[i, j, RAW_SUM], learner.raw_scores[i, j, RAW_SUM_SQ]
        return float(np.sqrt(max((squares - total**2 / n) / n, 0.0)))  # eq. 7
    return float(stats[i, TD_ERROR if growth.policy == TD_ERROR_POLICY else DISAGREEMENT])


# --- building ----------------------------------------------------------------------------------


def scale_of(centres):
    return float(np.abs(centres[:, None, :] - centres[None, :, :]).sum(axis=-1).max()) or 1.0


@st.composite
def policies(draw, max_splits=4):
    """A FuzzyQPolicy (Box or Discrete actions), maybe grown by a few splits, with random q."""
    membership = draw(st.sampled_from(["triangular", "crisp"]))
    d = draw(st.integers(1, 3))
    grid = draw(st.integers(2, 4 if d < 3 else 3))
    discrete = draw(st.booleans())
    if discrete:
        action_space = spaces.Discrete(draw(st.integers(1, 4)))
        centres = None
    else:
        action_space = spaces.Box(-1.0, 2.0, (draw(st.integers(1, 2)),), dtype=np.float64)
        centres = draw(st.integers(2, 3))
    max_rules = grid**d + 30
    policy = FuzzyQPolicy(
        spaces.Box(-1.0, 1.0, (d,), dtype=np.float64),
        action_space,
        membership=membership,
        grid=grid,
        max_rules=max_rules,
        action_centres=centres,
        seed=draw(st.integers(0, 2**16)),
    )
    for mode, pick in draw(
        st.lists(
            st.tuples(st.sampled_from([SPLIT_ALL, SPLIT_WIDEST, SPLIT_ACTION]), st.integers(0, 10**6)),
            max_size=max_splits,
        )
    ):
        split_picked_rule(policy, pick, mode, max_rules)
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    policy.learner.q[:] = rng.normal(0.0, 2.0, policy.learner.q.shape)
    return policy, rng


def workspace_of(policy, traces=False):
    layout = policy.layout
    return make_workspace(
        1, layout.n_dims, layout.node_capacity, layout.child_capacity, policy.n_actions, traces
    )


def settings_of(policy, gamma, trace_decay=0.0, converged_level=None, replacing=False, raw_decay=1.0):
    level = 0.99 / (1.0 - gamma) if converged_level is None else converged_level
    return Settings(
        float(gamma),
        float(trace_decay),
        float(level),
        bool(policy.discrete),
        scale_of(policy.centres_np),
        bool(replacing),
        float(raw_decay),
        0.0,  # step_size_decay: off
        0.0,  # exploration_visits: off
        0,  # replay_steps: off
    )


def n_nodes(policy):
    return int(policy.rulebase.counts[N_NODES])


def chosen_dense(policy, ws):
    count = int(ws.m1_count[0])
    chosen = np.full(n_nodes(policy), -1, dtype=np.int64)
    chosen[ws.m1_rules[0, :count]] = ws.m1_action[0, :count]
    return chosen


def act(policy, ws, x, epsilon):
    action = np.zeros(1 if policy.discrete else policy.centres_np.shape[1])
    act_one(
        x,
        policy.rulebase,
        policy.learner,
        ws,
        0,
        float(epsilon),
        0.0,
        policy.centres_np,
        policy.discrete,
        action,
    )
    return action


def update(policy, ws, y, reward, terminated, done, alpha, s):
    return update_one(
        y,
        float(reward),
        bool(terminated),
        bool(done),
        policy.rulebase,
        policy.learner,
        ws,
        0,
        float(alpha),
        s,
        policy.centres_np,
    )


observations = st.lists(st.floats(-1.2, 1.2), min_size=3, max_size=3)

# --- splitmix64 ---------------------------------------------------------------------------------


@FAST
@given(st.integers(0, MASK64))
def test_next_uniform_matches_splitmix64_and_lies_in_unit_interval(state):
    rng = np.array([state], dtype=np.uint64)
    reference = SplitMix64(state)
    for _ in range(5):
        u = next_uniform(rng)
        assert u == reference.uniform()
        assert 0.0 <= u < 1.0
        assert int(rng[0]) == reference.state


def test_next_uniform_reaches_zero_but_never_one():
    zero_state = (-0x9E3779B97F4A7C15) & MASK64  # the next state is 0, which mixes to 0
    assert next_uniform(np.array([zero_state], dtype=np.uint64)) == 0.0
    assert (2**53 - 1) / 2.0**53 < 1.0  # the largest value (z >> 11) can give


def test_next_uniform_is_deterministic_from_the_state():
    a, b = seed_state(7), seed_state(7)
    assert a.dtype == np.uint64 and a.shape == (1,)
    assert [next_uniform(a) for _ in range(50)] == [next_uniform(b) for _ in range(50)]
    assert seed_state(7)[0] != seed_state(8)[0]
    c = seed_state(7)
    first = [next_uniform(c) for _ in range(3)]
    c[0] = seed_state(7)[0]  # rewinding the state replays the stream
    assert [next_uniform(c) for _ in range(3)] == first


def test_next_uniform_is_roughly_uniform():
    rng = seed_state(12345)
    draws = np.array([next_uniform(rng) for _ in range(20_000)])
    counts = np.histogram(draws, bins=20, range=(0.0, 1.0))[0]
    chi2 = ((counts - 1000.0) ** 2 / 1000.0).sum()
    assert chi2 < 55.0  # df = 19: p ~ 2e-5
    assert abs(draws.mean() - 0.5) < 0.01
    assert abs(np.corrcoef(draws[:-1], draws[1:])[0, 1]) < 0.03


# --- small kernels ------------------------------------------------------------------------------


@FAST
@given(st.lists(st.integers(-3, 3), min_size=1, max_size=8))
def test_greedy_index_is_the_first_maximum(row):
    assert greedy_index(np.array(row, dtype=np.float64)) == int(np.argmax(row))


@FAST
@given(st.integers(1, 12), st.integers(1, 5), st.integers(0, 2**32 - 1))
def test_blended_values_and_state_value(n_rules, n_actions, seed):
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(20, n_actions))
    rules = rng.choice(20, n_rules, replace=False).astype(np.int64)
    mu = rng.random(n_rules) + 1e-3
    mu /= mu.sum()
    dense = np.zeros(20)
    dense[rules] = mu
    out = np.full(n_actions, np.nan)
    blended_values(q, rules, mu, n_rules, out)
    np.testing.assert_allclose(out, reference_blended(q, dense), atol=1e-12)
    for discrete in (False, True):
        value = state_value(q, rules, mu, n_rules, discrete)
        assert value == pytest.approx(reference_value(q, dense, discrete), abs=1e-12)


@FAST
@given(policies(), observations, st.floats(0.0, 1.0))
def test_act_one_matches_the_reference_policy(policy_rng, x, epsilon):
    policy, _ = policy_rng
    ws = workspace_of(policy)
    x = np.array(x[: policy.layout.n_dims])
    reference_rng = SplitMix64(int(policy.learner.rng[0]))
    action = act(policy, ws, x, epsilon)
    count = int(ws.m1_count[0])
    rules, mu = ws.m1_rules[0, :count], ws.m1_mu[0, :count]
    weights = normalised(x, policy.rulebase)
    assert (mu > 0).all() and set(np.flatnonzero(weights > 0).tolist()) <= set(rules.tolist())
    np.testing.assert_allclose(mu, weights[rules], atol=1e-12)
    chosen, expected = reference_choices(
        policy.learner.q, rules, mu, epsilon, reference_rng, policy.centres_np, policy.discrete
    )
    assert ws.m1_action[0, :count].tolist() == chosen
    np.testing.assert_allclose(action, expected, atol=1e-12)
    assert int(policy.learner.rng[0]) == reference_rng.state


# --- the TD update, eq. 4-6, and eq. 9 ---------------------------------------------------------


@FAST
@given(
    policies(),
    observations,
    observations,
    st.floats(-2.0, 2.0),
    st.booleans(),
    st.floats(0.01, 1.0),
    st.floats(0.0, 0.99),
    st.floats(0.0, 1.0),
)
def test_update_one_matches_the_reference_step(policy_rng, x, y, reward, terminated, alpha, gamma, epsilon):
    policy, rng = policy_rng
    d = policy.layout.n_dims
    x, y = np.array(x[:d]), np.array(y[:d])
    learner = policy.learner
    learner.convergence[:] = rng.uniform(0.0, 1.0 / (1.0 - gamma), learner.convergence.shape)
    learner.rule_stats[:] = rng.uniform(0.0, 1.0, learner.rule_stats.shape)
    ws = workspace_of(policy)
    s = settings_of(policy, gamma, converged_level=0.5 / (1.0 - gamma))
    act(policy, ws, x, epsilon)
    q, raw, conv, stats = (np.array(a, copy=True) for a in learner[:4])
    wx, wy, chosen = normalised(x, policy.rulebase), normalised(y, policy.rulebase), chosen_dense(policy, ws)
    expected = reference_step(
        q, conv, stats, raw, wx, chosen, wy, reward, terminated, alpha, s, policy.centres_np
    )
    delta = update(policy, ws, y, reward, terminated, terminated, alpha, s)
    assert delta == pytest.approx(expected, abs=1e-10)
    np.testing.assert_allclose(learner.q, q, atol=1e-10, err_msg="q of eq. 6")
    np.testing.assert_allclose(learner.convergence, conv, atol=1e-10, err_msg="c of eq. 9")
    np.testing.assert_allclose(learner.rule_stats, stats, atol=1e-10, err_msg="rule statistics")
    np.testing.assert_allclose(learner.raw_scores, raw, atol=1e-10, err_msg="raw scores of eq. 7")


@pytest.mark.parametrize("discrete", [False, True])
@pytest.mark.parametrize("terminated", [False, True])
def test_update_one_by_hand(discrete, terminated):
    """A crisp 2-cell table on [0, 1]: x = 0.25 is rule 0, y = 0.75 is rule 1."""
    action_space = spaces.Discrete(3) if discrete else spaces.Box(-1.0, 1.0, (1,))
    policy = FuzzyQPolicy(spaces.Box(0.0, 1.0, (1,)), action_space, membership="crisp", grid=2)
    policy.learner.q[:] = [[1.0, 2.0, 0.5], [3.0, -1.0, 4.0]]
    ws = workspace_of(policy)
    s = settings_of(policy, 0.9)
    act(policy, ws, np.array([0.25]), 0.0)
    assert ws.m1_action[0, 0] == 1  # greedy
    delta = update(policy, ws, np.array([0.75]), 0.5, terminated, terminated, 0.1, s)
    expected = 0.5 + (0.0 if terminated else 0.9 * 4.0) - 2.0
    assert delta == pytest.approx(expected)
    np.testing.assert_allclose(policy.learner.q[0], [1.0, 2.0 + 0.1 * expected, 0.5])
    np.testing.assert_allclose(policy.learner.q[1], [3.0, -1.0, 4.0])
    np.testing.assert_allclose(policy.learner.convergence[0], [0.0, 0.1 * 10.0, 0.0])


@FAST
@given(st.floats(0.01, 1.0), st.floats(0.0, 0.99), st.lists(st.floats(0.0, 1.0), min_size=1, max_size=30))
def test_convergence_estimate_approaches_qmax(alpha, gamma, weights):
    """eq. 9 over a run of visits: c_n = Qmax (1 - prod (1 - alpha mu_t)), and never above Qmax."""
    policy = FuzzyQPolicy(spaces.Box(0.0, 1.0, (1,)), spaces.Discrete(1), grid=2)
    ws = workspace_of(policy)
    s = settings_of(policy, gamma)
    q_max = 1.0 / (1.0 - gamma)
    expected = np.zeros(2)
    for w in weights:  # x = w puts mu_1 = w and mu_0 = 1 - w
        act(policy, ws, np.array([w]), 0.0)
        update(policy, ws, np.array([0.5]), 0.0, True, True, alpha, s)
        for i, mu in enumerate((1.0 - w, w)):
            expected[i] += alpha * mu * (q_max - expected[i])
    np.testing.assert_allclose(policy.learner.convergence[:2, 0], expected, atol=1e-10)
    assert (policy.learner.convergence[:2, 0] <= q_max + 1e-12).all()


# --- eq. 7: raw-score variance and its gate ---------------------------------------------------


@FAST
@given(st.lists(st.floats(-50.0, 50.0), min_size=0, max_size=40))
def test_raw_score_sd_against_np_std(values):
    raw = np.zeros((1, 1, 3))
    raw[0, 0] = [len(values), sum(values), sum(v * v for v in values)]
    sd = raw_score_sd(raw, 0, 0)
    assert np.isfinite(sd) and sd >= 0.0
    if values:
        assert sd == pytest.approx(np.std(values), abs=1e-5 * (1.0 + max(abs(v) for v in values)))
    else:
        assert sd == 0.0


@FAST
@given(policies(max_splits=2), st.integers(0, 2**32 - 1), st.floats(0.0, 1.0))
def test_raw_scores_record_the_observed_q_values(policy_rng, seed, epsilon):
    """Converged everywhere: each step appends q_t[i, a_i] after the update; SD = np.std."""
    policy, rng = policy_rng
    learner = policy.learner
    gamma = 0.9
    learner.convergence[:] = 1.0 / (1.0 - gamma)  # a fixed point of eq. 9
    ws = workspace_of(policy)
    s = settings_of(policy, gamma)
    d = policy.layout.n_dims
    observed: dict[tuple[int, int], list[float]] = {}
    x = rng.uniform(-1.0, 1.0, d)
    for _ in range(40):
        act(policy, ws, x, epsilon)
        rules, chosen = ws.m1_rules[0, : ws.m1_count[0]].copy(), ws.m1_action[0, : ws.m1_count[0]].copy()
        y = np.clip(x + rng.normal(0.0, 0.2, d), -1.0, 1.0)
        update(policy, ws, y, rng.normal(), False, False, 0.5, s)
        for i, j in zip(rules, chosen, strict=True):
            observed.setdefault((int(i), int(j)), []).append(float(learner.q[i, j]))
        x = y
    recorded = np.argwhere(learner.raw_scores[:, :, RAW_N] > 0)
    assert sorted(map(tuple, recorded.tolist())) == sorted(observed)
    for (i, j), values in observed.items():
        np.testing.assert_allclose(
            learner.raw_scores[i, j], [len(values), sum(values), sum(v * v for v in values)]
        )
        assert raw_score_sd(learner.raw_scores, i, j) == pytest.approx(np.std(values), abs=1e-6)


@FAST
@given(policies(max_splits=2), observations, observations, st.sampled_from(["none", "m1", "m2"]))
def test_raw_scores_only_accumulate_once_m1_and_m2_have_converged(policy_rng, x, y, unconverged):
    policy, rng = policy_rng
    d = policy.layout.n_dims
    x, y = np.array(x[:d]), np.array(y[:d])
    learner = policy.learner
    gamma = 0.9
    learner.convergence[:] = 1.0 / (1.0 - gamma)
    if unconverged != "none":  # one rule of M1 (or of M2) not converged on any action
        rules = np.flatnonzero(memberships_reference(x if unconverged == "m1" else y, policy.rulebase) > 0)
        learner.convergence[rng.choice(rules)] = 0.0
    ws = workspace_of(policy)
    act(policy, ws, x, 0.3)
    update(policy, ws, y, 1.0, False, False, 0.1, settings_of(policy, gamma))
    recorded = learner.raw_scores[:, :, RAW_N].sum()
    if unconverged == "none":
        assert recorded == ws.m1_count[0]  # one observation per active rule
    else:
        assert recorded == 0.0


# --- eligibility traces: FQL(lambda) -------------------------------------------------------------


@FAST
@given(
    policies(max_splits=3),
    st.floats(0.05, 0.95),
    st.floats(0.0, 0.5),
    st.integers(0, 2**32 - 1),
    st.integers(0, 14),
    st.booleans(),
    st.booleans(),
)
def test_traces_against_a_dense_fql_lambda_reference(
    policy_rng, decay, epsilon, seed, done_at, truncated, replacing
):
    """Traces accumulate (or replace), decay by trace_decay and are cut at an episode's end
    (done), while the bootstrap is only dropped on termination, not on truncation."""
    policy, _ = policy_rng
    rng = np.random.default_rng(seed)
    learner = policy.learner
    ws = workspace_of(policy, traces=True)
    gamma, alpha = 0.95, 0.3
    s = settings_of(policy, gamma, trace_decay=decay, replacing=replacing)
    d, n = policy.layout.n_dims, n_nodes(policy)
    q = learner.q.copy()
    trace = np.zeros_like(q)
    x = rng.uniform(-1.0, 1.0, d)
    for step in range(15):
        act(policy, ws, x, epsilon)
        wx, chosen = normalised(x, policy.rulebase), chosen_dense(policy, ws)
        done = step == done_at
        terminated = done and not truncated
        y = rng.uniform(-1.0, 1.0, d)
        reward = rng.normal()
        delta = update(policy, ws, y, reward, terminated, done, alpha, s)
        # the dense reference: e <- e + phi (replacing: e[i, a] <- max(e[i, a], phi), e[i, other] <- 0);
        # q <- q + alpha dQ e; e <- decay e; cut below the floor
        active = np.flatnonzero(wx > 0)
        q_sa = sum(wx[i] * q[i, chosen[i]] for i in active)
        expected = (
            reward
            + (0.0 if terminated else gamma * reference_value(q, normalised(y, policy.rulebase), s.discrete))
            - q_sa
        )
        assert delta == pytest.approx(expected, abs=1e-9)
        if replacing:
            kept = trace[active, chosen[active]]
            trace[active] = 0.0
            trace[active, chosen[active]] = np.maximum(kept, wx[active])
        else:
            trace[active, chosen[active]] += wx[active]
        q += alpha * expected * trace
        trace *= decay
        trace[trace.max(axis=1) < TRACE_FLOOR] = 0.0
        if done:
            trace[:] = 0.0
        np.testing.assert_allclose(learner.q[:n], q[:n], atol=1e-9, err_msg=f"q after step {step}")
        np.testing.assert_allclose(
            ws.trace[0, :n], trace[:n], atol=1e-12, err_msg=f"traces after step {step}"
        )
        x = rng.uniform(-1.0, 1.0, d) if done else y


def test_traces_with_decay_zero_are_plain_fql():
    """trace_decay = 0 takes the eq. 6 path; a tiny decay gives the same one-step update."""
    results = []
    for decay in (0.0, 1e-12):
        policy = FuzzyQPolicy(spaces.Box(-1.0, 1.0, (2,)), spaces.Box(-1.0, 1.0, (1,)), grid=3)
        policy.learner.q[:] = np.random.default_rng(0).normal(size=policy.learner.q.shape)
        ws = workspace_of(policy, traces=decay > 0)
        act(policy, ws, np.array([0.1, -0.3]), 0.0)
        update(
            policy,
            ws,
            np.array([0.2, 0.4]),
            1.0,
            False,
            False,
            0.2,
            settings_of(policy, 0.9, trace_decay=decay),
        )
        results.append(policy.learner.q.copy())
    np.testing.assert_allclose(results[0], results[1], atol=1e-12)


# --- expansion policies and specialisation ----------------------------------------------------


def make_learner(layout: RuleBaseLayout, n_actions: int, rng):
    capacity = layout.node_capacity
    q = rng.normal(size=(capacity, n_actions))
    raw = np.zeros((capacity, n_actions, 3))
    n = rng.integers(0, 40, (capacity, n_actions)).astype(np.float64)
    mean, spread = rng.normal(size=n.shape), rng.uniform(0.0, 2.0, n.shape)
    raw[..., RAW_N], raw[..., RAW_SUM], raw[..., RAW_SUM_SQ] = n, n * mean, n * (spread**2 + mean**2)
    stats = np.zeros((capacity, N_RULE_STATS))
    stats[:, VISITS] = rng.integers(0, 40, capacity)
    stats[:, TD_ERROR] = rng.uniform(0.0, 1.0, capacity) * (rng.random(capacity) < 0.8)
    stats[:, DISAGREEMENT] = rng.uniform(0.0, 1.0, capacity) * (rng.random(capacity) < 0.8)
    return Learner(q, raw, rng.uniform(0.0, 10.0, (capacity, n_actions)), stats, seed_state(0))


def make_rulebase_of(layout: RuleBaseLayout):
    d = layout.n_dims
    return make_rulebase(layout.kind, np.zeros(d), np.ones(d), layout.lattice_high(), initial_arrays(layout))


POLICIES = st.sampled_from([VARIANCE, TD_ERROR_POLICY, DISAGREEMENT_POLICY])


def growth_of(policy, mode=SPLIT_ALL, max_rules=0, n_splits=1, min_samples=0.0, **options):
    return make_growth(
        policy=policy,
        split_mode=mode,
        max_rules=max_rules,
        n_splits=n_splits,
        min_samples=min_samples,
        **options,
    )


def workspace_for(layout: RuleBaseLayout, n_actions: int):
    return make_workspace(1, layout.n_dims, layout.node_capacity, layout.child_capacity, n_actions, False)


@FAST
@given(POLICIES, st.integers(0, 40), st.integers(1, 4), st.booleans(), st.integers(0, 2**32 - 1))
def test_expansion_score_for_the_three_policies(policy, min_samples, n_actions, mature, seed):
    layout = RuleBaseLayout("triangular", (3, 3), 20)
    learner = make_learner(layout, n_actions, np.random.default_rng(seed))
    growth = growth_of(policy, min_samples=float(min_samples), mature=mature, converged_level=5.0)
    for i in range(layout.node_capacity):
        score = expansion_score(learner, i, growth)
        assert score == pytest.approx(reference_score(learner, i, growth), abs=1e-9)


def copy_state(rulebase, learner):
    rb = rulebase._replace(
        **{k: np.array(v, copy=True) for k, v in rulebase._asdict().items() if k != "kind"}
    )
    return rb, Learner(*(np.array(a, copy=True) for a in learner))


def reference_specialise(rulebase, learner, growth, ws):
    """Split the best-scoring rules (lowest index on ties) while the best stands out enough; a
    refused rule waits until some split changes the rule base (its REFUSED_AT mark)."""
    done = 0
    while done < growth.n_splits and rulebase.counts[N_RULES] < growth.max_rules:
        alive = np.flatnonzero(rulebase.alive[: int(rulebase.counts[N_NODES])] == 1)
        scores = {int(i): reference_score(learner, int(i), growth) for i in alive}
        evidence = [score for score in scores.values() if score >= 0.0]
        slots = rulebase.counts[N_CHILD_SLOTS]
        refused = {i for i in scores if learner.rule_stats[i, REFUSED_AT] == slots + 1}
        candidates = {i: score for i, score in scores.items() if i not in refused and score > 0.0}
        if not candidates:
            break
        top = max(candidates.values())
        best = min(i for i, score in candidates.items() if score == top)
        if growth.margin > 0.0 and top < growth.margin * float(np.median(evidence)):
            break
        if split_rule(rulebase, learner, best, growth, ws):
            done += 1
        else:
            learner.rule_stats[best, REFUSED_AT] = slots + 1
    return done


@FAST
@given(
    st.sampled_from(["triangular", "crisp"]),
    st.integers(1, 2),
    POLICIES,
    st.sampled_from([SPLIT_ALL, SPLIT_WIDEST, SPLIT_ACTION]),
    st.integers(0, 12),
    st.integers(1, 6),
    st.integers(0, 30),
    st.booleans(),
    st.sampled_from([0.0, 0.5, 1.0, 1.5, 3.0]),
    st.integers(0, 2**32 - 1),
)
def test_specialise_splits_the_highest_scoring_eligible_rules(
    membership, d, policy, mode, extra_rules, n_splits, min_samples, mature, margin, seed
):
    grid = (3,) * d
    layout = RuleBaseLayout(membership, grid, 3**d + extra_rules)
    rulebase, learner = make_rulebase_of(layout), make_learner(layout, 3, np.random.default_rng(seed))
    ref_rulebase, ref_learner = copy_state(rulebase, learner)
    growth = growth_of(
        policy,
        mode,
        layout.max_rules,
        n_splits,
        float(min_samples),
        mature=mature,
        converged_level=5.0,
        margin=margin,
    )
    done = specialise(rulebase, learner, growth, workspace_for(layout, 3))
    expected = reference_specialise(ref_rulebase, ref_learner, growth, workspace_for(layout, 3))
    assert done == expected
    for name, value in rulebase._asdict().items():
        np.testing.assert_array_equal(value, getattr(ref_rulebase, name), err_msg=name)
    for name, value in learner._asdict().items():
        np.testing.assert_array_equal(value, getattr(ref_learner, name), err_msg=name)
    assert int(rulebase.counts[N_RULES]) <= layout.max_rules


def _specialise(layout, learner, rulebase, policy, max_rules, n_splits, min_samples, **options):
    growth = growth_of(policy, SPLIT_ALL, max_rules, n_splits, min_samples, **options)
    return specialise(rulebase, learner, growth, workspace_for(layout, learner.q.shape[1]))


@pytest.mark.parametrize("policy, column", [(TD_ERROR_POLICY, TD_ERROR), (DISAGREEMENT_POLICY, DISAGREEMENT)])
def test_specialise_respects_min_samples(policy, column):
    layout = RuleBaseLayout("triangular", (5,), 30)
    rulebase = make_rulebase_of(layout)
    learner = make_learner(layout, 2, np.random.default_rng(0))
    learner.rule_stats[:] = 0.0
    learner.rule_stats[:5, VISITS] = [20, 3, 20, 20, 20]
    learner.rule_stats[:5, column] = [0.1, 0.9, 0.0, 0.5, 0.2]  # rule 1 scores best, too few visits
    assert _specialise(layout, learner, rulebase, policy, 30, 1, 10.0) == 1
    assert rulebase.alive[:5].tolist() == [1, 1, 1, 0, 1]
    assert _specialise(layout, learner, rulebase, policy, 30, 1, 3.0) == 1  # now rule 1 may go
    assert rulebase.alive[1] == 0


def test_specialise_variance_needs_raw_scores_of_the_greedy_action():
    layout = RuleBaseLayout("crisp", (4,), 30)
    rulebase = make_rulebase_of(layout)
    learner = make_learner(layout, 2, np.random.default_rng(0))
    learner.rule_stats[:, VISITS] = 50
    learner.q[:4] = [[1.0, 0.0]] * 4  # greedy action 0
    learner.raw_scores[:] = 0.0
    # rule 0: a large spread, but on its non-greedy action; rule 2: spread on the greedy action
    learner.raw_scores[0, 1] = [50, 0.0, 50 * 9.0]
    learner.raw_scores[2, 0] = [50, 50 * 1.0, 50 * (1.0 + 0.25)]  # SD 0.5
    learner.raw_scores[3, 0] = [5, 5 * 1.0, 5 * (1.0 + 4.0)]  # SD 2, but only 5 samples
    assert _specialise(layout, learner, rulebase, VARIANCE, 30, 1, 10.0) == 1
    assert rulebase.alive[:4].tolist() == [1, 1, 0, 1]
    assert _specialise(layout, learner, rulebase, VARIANCE, 30, 5, 10.0) == 0  # nothing eligible


def test_specialise_stops_at_the_budget():
    layout = RuleBaseLayout("triangular", (5,), 8)
    rulebase = make_rulebase_of(layout)
    learner = make_learner(layout, 2, np.random.default_rng(0))
    learner.rule_stats[:, VISITS] = 50
    learner.rule_stats[:, TD_ERROR] = 1.0
    done = _specialise(layout, learner, rulebase, TD_ERROR_POLICY, 8, 10, 0.0)
    assert 1 <= done < 10
    assert int(rulebase.counts[N_RULES]) <= 8
