"""The batched engine learns exactly what HFQL.learn learns, and reports what it measured."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from sb3_hfql import HFQL
from sb3_hfql.batched import LEARNER_BUFFERS, random_starts, run_batch
from sb3_hfql.batched import test_grid as grid_points

EPISODE_STEPS = 300


class StartSequence(gym.Wrapper):
    """Start each episode from the next state of a fixed list, as the paper's trials do."""

    def __init__(self, env: gym.Env, starts: np.ndarray):
        super().__init__(env)
        self.starts = starts
        self.episode = 0

    def reset(self, **kwargs):
        state = self.starts[self.episode]
        self.episode += 1
        return self.env.reset(options={"state": (float(state[0]), float(state[1]))})


SETTINGS = {
    "QL": dict(membership="crisp", grid=5),
    "FQL": dict(membership="triangular", grid=5),
    "HQL": dict(membership="crisp", grid=2, max_rules=25, min_samples=3),
    "HFQL": dict(membership="triangular", grid=2, max_rules=25, min_samples=3),
    "HFQL-td": dict(
        membership="triangular", grid=2, max_rules=25, min_samples=3, expansion_policy="td_error"
    ),
    "FQL(lambda)": dict(membership="triangular", grid=4, trace_lambda=0.8),
    "HQL(lambda) replacing": dict(
        membership="crisp", grid=2, max_rules=25, min_samples=3, trace_lambda=0.95, trace_kind="replacing"
    ),
    "HFQL mature, margin, interval": dict(
        membership="triangular",
        grid=2,
        max_rules=25,
        min_samples=3,
        split_maturity=True,
        split_margin=1.2,
        split_interval=2,
    ),
    "HFQL replace, window, widest": dict(
        membership="triangular",
        grid=2,
        max_rules=25,
        min_samples=3,
        split_geometry="replace",
        raw_score_window=40,
        split_dims="widest",
    ),
    "HFQL each step": dict(membership="triangular", grid=2, max_rules=25, min_samples=3, split_timing="step"),
    # issue 18's learner levers, through the same kernels
    "FQL per-rule steps, visit exploration": dict(
        membership="triangular", grid=5, step_size_decay=0.6, exploration_visits=30.0
    ),
    "HFQL(lambda) per-rule steps": dict(
        membership="triangular", grid=2, max_rules=25, min_samples=3, trace_lambda=0.9, step_size_decay=0.5
    ),
    "FQL replay": dict(membership="triangular", grid=4, replay_buffer_size=300, replay_steps=3),
    "HFQL(lambda) replay, per-rule steps": dict(
        membership="triangular",
        grid=2,
        max_rules=25,
        min_samples=3,
        trace_lambda=0.9,
        replay_buffer_size=50,
        step_size_decay=0.5,
    ),
    "HQL visit exploration, 5 candidates": dict(
        membership="crisp", grid=2, max_rules=25, min_samples=3, exploration_visits=10.0, action_centres=5
    ),
    "FQL over 4 tilings": dict(membership="triangular", grid=4, tilings=4),
    "QL over 3 tilings, replay": dict(membership="crisp", grid=5, tilings=3, replay_buffer_size=100),
    "HQL each step, interval 3": dict(
        membership="crisp", grid=2, max_rules=25, min_samples=3, split_timing="step", split_interval=3
    ),
}


@pytest.mark.parametrize("name", sorted(SETTINGS))
def test_engine_matches_hfql_learn_step_for_step(name):
    # growth without the default pacing unless a setting asks for it, so 25 rules fill in the test
    eager = dict(split_maturity=False, split_margin=0.0)
    kwargs = dict(
        eager, **SETTINGS[name], learning_rate=0.2, gamma=0.95, q_init=0.5, convergence_tolerance=0.5
    )
    epsilon, seed, n_episodes = 0.2, 7, 12
    starts = random_starts(np.random.default_rng(3), n_episodes + 1)
    result = run_batch(
        kwargs,
        starts[None, :n_episodes],
        np.array([seed]),
        epsilon,
        grid_points(3),
        max_episode_steps=EPISODE_STEPS,
    )
    total = int(result.env_steps[0])
    assert total > n_episodes  # the episodes did run

    env = StartSequence(gym.make("sb3_hfql/PaperMountainCar-v0", max_episode_steps=EPISODE_STEPS), starts)
    model = HFQL(env, seed=seed, exploration_initial_eps=epsilon, exploration_final_eps=epsilon, **kwargs)
    model.learn(total)
    assert model._episode_num == n_episodes

    engine = result.model(0)
    if (
        kwargs.get("split_timing", "episode") == "episode"
        and n_episodes % kwargs.get("split_interval", 1) == 0
    ):
        engine.specialise()  # HFQL.learn specialises once more as its last episode ends
    for name_ in LEARNER_BUFFERS:
        np.testing.assert_array_equal(
            getattr(model.policy, name_).numpy(), getattr(engine.policy, name_).numpy(), err_msg=name_
        )
    if kwargs.get("max_rules"):
        assert model.n_rules > 4  # the comparison covered grown rule bases


def test_engine_is_deterministic_and_seeds_matter():
    starts = np.stack([random_starts(np.random.default_rng(0), 5)] * 3)
    kwargs = dict(membership="triangular", grid=4, learning_rate=0.1)
    a = run_batch(
        kwargs, starts, np.array([1, 1, 2]), 0.1, grid_points(4), test_every=5, max_episode_steps=500
    )
    b = run_batch(
        kwargs, starts, np.array([1, 1, 2]), 0.1, grid_points(4), test_every=5, max_episode_steps=500
    )
    np.testing.assert_array_equal(a.arrays["q"], b.arrays["q"])
    np.testing.assert_array_equal(a.arrays["q"][0], a.arrays["q"][1])
    assert not np.array_equal(a.arrays["q"][0], a.arrays["q"][2])
    assert a.curve_steps.shape == (3, 1) and a.curve_completed.shape == (3, 1)
    np.testing.assert_array_equal(
        a.curve_completed[:, -1], a.completed
    )  # the last curve point is the final test
    assert a.steps_per_second > 0 and (a.env_steps > 0).all()
    assert (0 <= a.completed).all() and (a.completed <= 1).all()


def test_grid_points_cover_the_state_space_inside_the_bounds():
    points = grid_points(10)
    assert points.shape == (100, 2)
    assert points[:, 0].min() > -1.2 and points[:, 0].max() < 0.5
    assert points[:, 1].min() > -0.07 and points[:, 1].max() < 0.07
    assert len(np.unique(points[:, 0])) == 10 and len(np.unique(points[:, 1])) == 10


def test_run_batch_rejects_bad_shapes_and_schedules():
    starts = random_starts(np.random.default_rng(0), 3)
    with pytest.raises(ValueError, match=r"starts must be \(L, E, 2\)"):
        run_batch({}, starts, np.array([0]), 0.1, grid_points(2))
    with pytest.raises(ValueError, match="constant learning_rate"):
        run_batch({"learning_rate": lambda p: 0.1}, starts[None], np.array([0]), 0.1, grid_points(2))
