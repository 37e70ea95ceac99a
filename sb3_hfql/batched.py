"""Many independent learners at once, on compiled env dynamics: the paper's protocol.

``run_batch`` trains L learners in parallel (numba ``prange``) on the paper's mountain car,
each from its own sequence of episode start states and its own random stream, and tests
each greedy policy on a set of test points every ``test_every`` episodes. It calls the
same kernels as ``HFQL.learn`` (``act_one``, ``update_one``, ``specialise``), and it builds
every learner from a template ``HFQL`` model, so one learner here and ``HFQL.learn`` on
``sb3_hfql/PaperMountainCar-v0`` with the same seed and start states learn the same q table
step for step (``tests/test_batched.py`` checks it).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numba
import numpy as np

from sb3_hfql.config import format_bytes, memory_limit
from sb3_hfql.envs.mountain_car import POSITION_HIGH, POSITION_LOW, mountain_car_step
from sb3_hfql.hfql import HFQL
from sb3_hfql.learning.expansion import (
    growth_due,
    may_split_matched,
    specialise,
    specialise_matched,
    split_cost,
)
from sb3_hfql.learning.kernels import (
    HOT,
    Learner,
    act_one,
    choose_for_match_set,
    find_match_set,
    make_replay,
    make_workspace,
    remember_and_replay,
    replay_bytes,
    reuse_next_match_set,
    seed_state,
    update_one,
)
from sb3_hfql.policies import TRAINED_BUFFERS as LEARNER_BUFFERS
from sb3_hfql.rulebase.geometry import INDEX_FIELDS, N_CHILD_SLOTS, N_NODES, N_RULES, RuleBase

ENV_ID = "sb3_hfql/PaperMountainCar-v0"


@numba.njit(cache=True)
def _clip_observation(position, velocity, obs):
    obs[0] = min(max(position, POSITION_LOW), POSITION_HIGH)
    obs[1] = velocity


@numba.njit(**HOT)
def greedy_test(rulebase, learner, ws, centres, test_points, max_steps, obs, action):
    """Greedy runs from each test point, read both ways the paper's completion can be read.

    Returns (mean steps of the runs that reach the goal, fraction reaching the goal,
    fraction whose summed reward is > 0). The last is the paper's "positive reward signal":
    a wall hit costs -1 and the goal pays 1 - |v|/0.07 < 1, so a run counts only if it
    reaches the goal without touching the wall. obs (2,) and action (action_dim,) are scratch.
    """
    reached = 0
    positive = 0
    total_steps = 0
    for p in range(test_points.shape[0]):
        position, velocity = test_points[p, 0], test_points[p, 1]
        summed = 0.0
        for step in range(max_steps):
            _clip_observation(position, velocity, obs)
            act_one(obs, rulebase, learner, ws, 0, 0.0, 0.0, centres, False, action)
            position, velocity, reward, terminated = mountain_car_step(position, velocity, action[0])
            summed += reward
            if terminated:
                reached += 1
                total_steps += step + 1
                break
        if summed > 0.0:
            positive += 1
    mean_steps = total_steps / reached if reached > 0 else np.nan
    n = test_points.shape[0]
    return mean_steps, reached / n, positive / n


@numba.njit(**HOT)
def run_episode(
    rulebase,
    learner,
    ws,
    settings,
    centres,
    start,
    alpha,
    epsilon,
    max_steps,
    obs,
    next_obs,
    action,
    growth,
    grow_each_step,
    replay,
):
    """One training episode from start (position, velocity); returns the steps taken.

    With grow_each_step, specialise_matched runs after every update (growth's interval
    already checked by the caller); a split makes the next action find its match set afresh.
    replay: the Replay buffer, or None when replay is off.
    """
    position, velocity = start[0], start[1]
    _clip_observation(position, velocity, obs)
    fresh = True  # obs needs its own match set: the first step, or a split since the update
    for step in range(max_steps):
        # One call site for both ways of acting (each inlined call costs seconds of compilation).
        if fresh:
            count = find_match_set(obs, rulebase, ws, ws.m1_rules[0], ws.m1_mu[0])
        else:  # the match set update_one found for this observation
            count = reuse_next_match_set(ws, 0)
        choose_for_match_set(
            learner, ws, 0, count, epsilon, settings.exploration_visits, centres, False, action
        )
        position, velocity, reward, terminated = mountain_car_step(position, velocity, action[0])
        # SB3's VecEnvs hand rewards over in float32; rounding alike keeps both paths identical.
        reward = float(np.float32(reward))
        _clip_observation(position, velocity, next_obs)
        done = terminated or step == max_steps - 1
        update_one(next_obs, reward, terminated, done, rulebase, learner, ws, 0, alpha, settings, centres)
        # None (replay off): numba drops the branch. The call's mere presence (not inlined: it
        # passes every tuple's arrays) triples the cost of a step.
        if replay is not None:
            remember_and_replay(
                replay,
                obs,
                action,
                reward,
                next_obs,
                terminated,
                rulebase,
                learner,
                ws,
                alpha,
                settings,
                centres,
            )
        obs[0], obs[1] = next_obs[0], next_obs[1]  # (no NRT here: element by element)
        fresh = (
            grow_each_step
            and may_split_matched(rulebase, learner, growth, ws)
            and specialise_matched(rulebase, learner, growth, ws) > 0
        )
        if done:
            return step + 1
    return max_steps


@numba.njit(cache=True)
def train_learner(
    rulebase,
    learner,
    ws,
    settings,
    centres,
    starts,
    alpha,
    epsilon,
    max_episode_steps,
    hierarchical,
    growth,
    test_points,
    test_every,
    test_max_steps,
    curve,
    growth_log,
    replay_size,
):
    """One learner through len(starts) episodes; returns its env steps.

    Writes curve (T, 3): greedy_test every test_every episodes; and growth_log (3,): the
    episodes of the first and the last split and the number of splits (-1, -1, 0: none).
    replay_size: the replay buffer's transitions, or None for no replay (the engine is then
    compiled without the replay kernels; allocated here, not in _train_all's parallel loop).
    """
    if replay_size is None:
        replay = None
    else:
        replay = make_replay(replay_size, rulebase.obs_low.shape[0], centres.shape[1])
    obs = np.zeros(2)
    next_obs = np.zeros(2)
    action = np.zeros(centres.shape[1])
    env_steps = 0
    growth_log[0], growth_log[1], growth_log[2] = -1, -1, 0
    for episode in range(starts.shape[0]):
        slots = rulebase.counts[N_CHILD_SLOTS]  # grows with every split
        due = hierarchical and growth_due(growth, episode)
        if due and not growth.each_step:  # Algorithm 2, line 1
            specialise(rulebase, learner, growth, ws)
        env_steps += run_episode(
            rulebase,
            learner,
            ws,
            settings,
            centres,
            starts[episode],
            alpha,
            epsilon,
            max_episode_steps,
            obs,
            next_obs,
            action,
            growth,
            due and growth.each_step,
            replay,
        )
        if rulebase.counts[N_CHILD_SLOTS] != slots:
            if growth_log[0] < 0:
                growth_log[0] = episode
            growth_log[1] = episode
            growth_log[2] += _splits_between(rulebase, slots)
        if test_every > 0 and (episode + 1) % test_every == 0:
            row = (episode + 1) // test_every - 1
            curve[row, 0], curve[row, 1], curve[row, 2] = greedy_test(
                rulebase, learner, ws, centres, test_points, test_max_steps, next_obs, action
            )
    return env_steps


@numba.njit(cache=True)
def _splits_between(rulebase, slots):
    """Splits since the child slots stood at ``slots``: the nodes whose children start there."""
    count = 0
    for node in range(rulebase.counts[N_NODES]):
        if (
            rulebase.alive[node] == 0
            and rulebase.child_start[node] >= slots
            and rulebase.child_count[node] > 0
        ):
            count += 1
    return count


@numba.njit(cache=True, parallel=True)
def _train_all(
    kind,
    obs_low,
    obs_high,
    lattice_high,
    root_shape,
    root_strides,
    tiling_offset,
    centre,
    width,
    weight,
    alive,
    child_start,
    child_count,
    child_index,
    counts,
    cell_shape,
    cell_strides,
    cell_scale,
    cell_start,
    cell_rules,
    index_valid,
    q,
    raw_scores,
    convergence,
    rule_stats,
    rng,
    settings,
    centres,
    starts,
    alpha,
    epsilon,
    max_episode_steps,
    hierarchical,
    growth,
    traces,
    test_points,
    test_every,
    test_max_steps,
    curves,
    env_steps,
    growth_logs,
    replay_size,
):
    n_dims = obs_low.shape[0]
    for lane in numba.prange(q.shape[0]):
        rulebase = RuleBase(
            kind,
            obs_low,
            obs_high,
            lattice_high,
            root_shape,
            root_strides,
            tiling_offset,
            centre[lane],
            width[lane],
            weight[lane],
            alive[lane],
            child_start[lane],
            child_count[lane],
            child_index[lane],
            counts[lane],
            cell_shape,
            cell_strides,
            cell_scale,
            cell_start[lane],
            cell_rules[lane],
            index_valid[lane],
        )
        learner = Learner(q[lane], raw_scores[lane], convergence[lane], rule_stats[lane], rng[lane])
        ws = make_workspace(1, n_dims, centre.shape[1], child_index.shape[1], q.shape[2], traces)
        env_steps[lane] = train_learner(
            rulebase,
            learner,
            ws,
            settings,
            centres,
            starts[lane],
            alpha,
            epsilon,
            max_episode_steps,
            hierarchical,
            growth,
            test_points,
            test_every,
            test_max_steps,
            curves[lane],
            growth_logs[lane],
            replay_size,
        )


@dataclass
class BatchResult:
    """What run_batch measured, per learner (leading axis L)."""

    steps: np.ndarray  # mean steps to the goal over the test points that reach it (final test)
    completed: np.ndarray  # fraction of test points reaching the goal (final test)
    positive: np.ndarray  # fraction of test points whose summed reward is > 0 (the paper's reading)
    curve_steps: np.ndarray  # (L, T) the same, every test_every episodes
    curve_completed: np.ndarray  # (L, T)
    curve_positive: np.ndarray  # (L, T)
    n_rules: np.ndarray
    env_steps: np.ndarray  # training steps taken
    first_split: np.ndarray  # (L,) episode of the first split (-1: none)
    last_split: np.ndarray  # (L,) episode of the last split (-1: none)
    n_splits: np.ndarray  # (L,) splits made
    budget_full: np.ndarray  # (L,) bool: no rule can split any more within the budget
    seconds: float  # wall-clock of the compiled run
    model_kwargs: dict[str, Any]
    arrays: dict[str, np.ndarray] = field(repr=False)

    @property
    def steps_per_second(self) -> float:
        return float(self.env_steps.sum() / max(self.seconds, 1e-9))

    def model(self, lane: int) -> HFQL:
        """The learned rule base of one learner as an HFQL model on the Gymnasium env."""
        model = HFQL(ENV_ID, **self.model_kwargs)
        model.policy.copy_trained({name: values[lane] for name, values in self.arrays.items()})
        return model


def run_batch(
    model_kwargs: dict[str, Any],
    starts: np.ndarray,
    seeds: np.ndarray,
    epsilon: float,
    test_points: np.ndarray,
    test_every: int = 0,
    test_max_steps: int = 1000,
    max_episode_steps: int = 10_000,
) -> BatchResult:
    """Train len(seeds) learners of ``HFQL(ENV_ID, **model_kwargs)`` on the compiled mountain car.

    :param model_kwargs: HFQL constructor arguments (rule base, learning rate as a float, gamma, ...)
    :param starts: (L, E, 2) start states (position, velocity) of each learner's E episodes
    :param seeds: (L,) seeds of each learner's exploration stream (as ``HFQL(seed=...)``)
    :param epsilon: constant per-rule exploration rate
    :param test_points: (P, 2) start states of the greedy test
    :param test_every: episodes between two greedy tests (0: only the final test)
    """
    starts = np.ascontiguousarray(starts, dtype=np.float64)
    seeds = np.asarray(seeds, dtype=np.int64)
    n_learners, n_episodes = starts.shape[0], starts.shape[1]
    if starts.ndim != 3 or starts.shape[2] != 2 or seeds.shape != (n_learners,):
        raise ValueError(f"starts must be (L, E, 2) and seeds (L,), got {starts.shape} and {seeds.shape}")
    alpha = model_kwargs.get("learning_rate", 0.1)
    if callable(alpha):
        raise ValueError("run_batch takes a constant learning_rate (a float), not a schedule")
    template = HFQL(ENV_ID, seed=0, **model_kwargs)
    policy = template.policy
    if policy.discrete:
        raise ValueError("run_batch runs the Box-action mountain car; drop the Discrete-action settings")
    if policy.averages_q:
        raise ValueError(
            f"run_batch's greedy tests read q itself, so q_average_steps={template.q_average_steps} would "
            f"change nothing it measures; drop q_average_steps (HFQL.learn supports it)"
        )
    replay_size = int(template.replay_buffer_size)
    needed = n_learners * replay_bytes(replay_size, 2, policy.centres_np.shape[1])
    if needed > memory_limit():
        raise ValueError(
            f"{n_learners} learners with replay_buffer_size={replay_size:,} would need {format_bytes(needed)} "
            f"for their buffers, above the limit of {format_bytes(memory_limit())}; run fewer learners at once "
            f"or lower replay_buffer_size"
        )
    arrays = {name: np.stack([getattr(policy, name).numpy()] * n_learners) for name in LEARNER_BUFFERS}
    arrays["rng_state"] = np.stack([seed_state(int(s) & 0x7FFFFFFF).view(np.int64) for s in seeds])
    rb = policy.rulebase
    growth = template.expansion_settings
    index = {name: np.stack([getattr(rb, name)] * n_learners) for name in INDEX_FIELDS[3:]}
    n_tests = n_episodes // test_every if test_every > 0 else 0
    curves = np.full((n_learners, max(n_tests, 1), 3), np.nan)
    env_steps = np.zeros(n_learners, dtype=np.int64)
    growth_logs = np.zeros((n_learners, 3), dtype=np.int64)
    test_points = np.ascontiguousarray(test_points, dtype=np.float64)
    start = time.perf_counter()
    _train_all(
        rb.kind,
        rb.obs_low,
        rb.obs_high,
        rb.lattice_high,
        rb.root_shape,
        rb.root_strides,
        rb.tiling_offset,
        arrays["centre"],
        arrays["width"],
        arrays["weight"],
        arrays["alive"],
        arrays["child_start"],
        arrays["child_count"],
        arrays["child_index"],
        arrays["counts"],
        rb.cell_shape,
        rb.cell_strides,
        rb.cell_scale,
        index["cell_start"],
        index["cell_rules"],
        index["index_valid"],
        arrays["q"],
        arrays["raw_scores"],
        arrays["convergence"],
        arrays["rule_stats"],
        arrays["rng_state"].view(np.uint64),
        template.kernel_settings,
        policy.centres_np,
        starts,
        float(alpha),
        float(epsilon),
        int(max_episode_steps),
        template.hierarchical,
        growth,
        template.resolved("trace_lambda") > 0,
        test_points,
        int(test_every),
        int(test_max_steps),
        curves,
        env_steps,
        growth_logs,
        replay_size if replay_size > 0 else None,
    )
    seconds = time.perf_counter() - start
    final = np.array(
        [_final_test(template, arrays, lane, test_points, test_max_steps) for lane in range(n_learners)]
    )
    return BatchResult(
        steps=final[:, 0],
        completed=final[:, 1],
        positive=final[:, 2],
        curve_steps=curves[:, :n_tests, 0],
        curve_completed=curves[:, :n_tests, 1],
        curve_positive=curves[:, :n_tests, 2],
        n_rules=arrays["counts"][:, N_RULES].copy(),
        env_steps=env_steps,
        first_split=growth_logs[:, 0].copy(),
        last_split=growth_logs[:, 1].copy(),
        n_splits=growth_logs[:, 2].copy(),
        budget_full=final[:, 3].astype(bool),
        seconds=seconds,
        model_kwargs=dict(model_kwargs),
        arrays=arrays,
    )


def _final_test(template: HFQL, arrays: dict, lane: int, test_points: np.ndarray, max_steps: int):
    """The greedy test of one learner, run on the template's policy loaded with that learner,
    and whether its rule base is full: (steps, reached, positive, full)."""
    policy = template.policy
    policy.copy_trained({name: values[lane] for name, values in arrays.items()})
    obs, action = np.zeros(2), np.zeros(policy.centres_np.shape[1])
    ws = policy.predict_workspace
    test = greedy_test(
        policy.rulebase, policy.learner, ws, policy.centres_np, test_points, max_steps, obs, action
    )
    full = template.hierarchical and _budget_full(
        policy.rulebase, policy.learner, template.expansion_settings, ws
    )
    return (*test, float(full))


@numba.njit(cache=True)
def _budget_full(rulebase, learner, growth, ws):
    """True if specialise can split no more: the budget is reached, or no split fits in it."""
    if rulebase.counts[N_RULES] >= growth.max_rules:
        return True
    for node in range(rulebase.counts[N_NODES]):
        cost = split_cost(rulebase, learner, node, growth, ws)
        if cost >= 0 and rulebase.counts[N_RULES] + cost <= growth.max_rules:
            return False
    return True


def test_grid(n: int = 10) -> np.ndarray:
    """The paper's test points: the centres of an n x n grid of cells over the state space."""
    position = POSITION_LOW + (np.arange(n) + 0.5) * (POSITION_HIGH - POSITION_LOW) / n
    velocity = -0.07 + (np.arange(n) + 0.5) * 0.14 / n
    return np.array([(p, v) for p in position for v in velocity])


def random_starts(rng: np.random.Generator, n_episodes: int) -> np.ndarray:
    """Episode start states as the paper draws them: uniform position and velocity."""
    return np.column_stack(
        [rng.uniform(POSITION_LOW, POSITION_HIGH, n_episodes), rng.uniform(-0.07, 0.07, n_episodes)]
    )
