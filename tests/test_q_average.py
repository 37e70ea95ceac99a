"""q_average_steps: the greedy policy acts on a moving average of q (Polyak averaging; ours, not
the paper's). Training acts and learns on q, unchanged; predict, the rules, the exports and the
deployed controllers read the average; its state is saved, copied and validated with the policy.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest
from deploy_models import checked_states
from stable_baselines3.common.callbacks import BaseCallback

from sb3_hfql import HFQL
from sb3_hfql.batched import run_batch
from sb3_hfql.deploy import greedy_controller
from sb3_hfql.rulebase.geometry import N_NODES
from sb3_hfql.rulebase.validate import AVERAGE_BUFFERS


def grown_model(**kwargs):
    """A crisp rule base that grows (its splits add rows the average must pick up)."""
    return HFQL(
        "MountainCarContinuous-v0",
        membership="crisp",
        grid=3,
        max_rules=30,
        min_samples=5,
        seed=3,
        **kwargs,
    )


class ReferenceAverage(BaseCallback):
    """The average by hand, after each env step: a row new to the rule base starts from its q, then
    every row moves 1/N of the way towards q."""

    def __init__(self, steps: int):
        super().__init__()
        self.steps = steps
        self.average: np.ndarray | None = None
        self.rows = 0

    def _on_step(self) -> bool:
        policy = self.model.policy
        q = policy.q.numpy()
        n_nodes = int(policy.counts[N_NODES])
        if self.average is None:
            self.average = np.zeros_like(q)
        self.average[self.rows : n_nodes] = q[self.rows : n_nodes]
        self.rows = n_nodes
        self.average[:n_nodes] += (q[:n_nodes] - self.average[:n_nodes]) / self.steps
        return True


def test_the_average_moves_one_nth_of_the_way_to_q_each_env_step_and_new_rules_start_from_q():
    model = grown_model(q_average_steps=40)
    reference = ReferenceAverage(40)
    model.learn(3000, callback=reference)
    assert model.n_rules > 9, "the rule base should have split for this test to see new rows"
    policy = model.policy
    n_nodes = int(policy.counts[N_NODES])
    assert reference.average is not None
    np.testing.assert_allclose(policy.q_average.numpy()[:n_nodes], reference.average[:n_nodes], rtol=1e-12)
    assert not np.allclose(policy.q_average.numpy()[:n_nodes], policy.q.numpy()[:n_nodes])


def test_training_is_unchanged_and_the_greedy_policy_reads_the_average():
    plain, averaged = grown_model(), grown_model(q_average_steps=500)
    plain.learn(3000)
    averaged.learn(3000)
    for name in ("q", "centre", "width", "alive", "rule_stats"):  # the rule base learned the same
        np.testing.assert_array_equal(
            getattr(averaged.policy, name).numpy(), getattr(plain.policy, name).numpy()
        )
    states = checked_states(averaged, seed=5, outside=False)[:2000]
    acting_on_average = copy.deepcopy(plain)
    with np.errstate(all="ignore"):
        acting_on_average.policy.q.copy_(averaged.policy.q_average)
    expected = acting_on_average.predict(states, deterministic=True)[0]
    np.testing.assert_array_equal(averaged.predict(states, deterministic=True)[0], expected)
    assert not np.array_equal(plain.predict(states, deterministic=True)[0], expected)
    rules = {(rule.index, rule.greedy) for rule in averaged.rules()}
    assert rules == {(rule.index, rule.greedy) for rule in acting_on_average.rules()}
    controller = greedy_controller(averaged)
    np.testing.assert_array_equal(controller.act(states), greedy_controller(acting_on_average).act(states))


def test_a_time_constant_of_one_step_acts_on_q_itself():
    plain, averaged = grown_model(), grown_model(q_average_steps=1)
    plain.learn(2000)
    averaged.learn(2000)
    n_nodes = int(averaged.policy.counts[N_NODES])
    np.testing.assert_array_equal(
        averaged.policy.q_average.numpy()[:n_nodes], averaged.policy.q.numpy()[:n_nodes]
    )
    states = checked_states(plain, seed=6, outside=False)[:1000]
    np.testing.assert_array_equal(
        averaged.predict(states, deterministic=True)[0], plain.predict(states, deterministic=True)[0]
    )


def test_the_average_is_saved_copied_exported_and_trained_on(tmp_path):
    model = grown_model(q_average_steps=300)
    model.learn(2000)
    states = checked_states(model, seed=7, outside=False)[:1000]
    expected = model.predict(states, deterministic=True)[0]
    model.save(tmp_path / "m.zip")
    loaded = HFQL.load(tmp_path / "m.zip")
    model.export(tmp_path / "e")
    imported = HFQL.from_export(tmp_path / "e")
    for other in (loaded, imported, copy.deepcopy(model)):
        assert other.q_average_steps == 300
        np.testing.assert_array_equal(other.policy.q_average.numpy(), model.policy.q_average.numpy())
        np.testing.assert_array_equal(other.predict(states, deterministic=True)[0], expected)
    loaded.set_env(model.get_env())
    loaded.learn(500, reset_num_timesteps=False)  # a loaded model goes on averaging
    assert not np.array_equal(loaded.policy.q_average.numpy(), model.policy.q_average.numpy())


def test_a_model_without_it_has_no_average_buffers():
    policy = grown_model().policy
    assert not policy.averages_q
    assert not set(AVERAGE_BUFFERS) & set(policy.state_dict())
    assert policy.acting_learner() is policy.learner


@pytest.mark.parametrize("value", [0, -5, 1.5, "long", True, 10**10])
def test_bad_q_average_steps_name_the_setting_and_the_fix(value):
    with pytest.raises(
        ValueError, match=r"q_average_steps must be a whole number in \[1, .*None acts on q itself"
    ):
        HFQL("MountainCarContinuous-v0", q_average_steps=value)


def test_a_crafted_row_count_is_refused_before_anything_is_loaded():
    model = grown_model(q_average_steps=10)
    state = {name: tensor.clone() for name, tensor in model.policy.state_dict().items()}
    for rows in (-1, int(model.policy.counts[N_NODES]) + 1):
        state["q_average_rows"][0] = rows
        with pytest.raises(ValueError, match=r"q_average_rows.*0 <= rows <= n_nodes"):
            model.policy.load_state_dict(state)
    assert int(model.policy.q_average_rows[0]) == 0


def test_parameters_of_a_model_built_otherwise_are_refused_naming_the_setting():
    averaged, plain = grown_model(q_average_steps=10), grown_model()
    for source, target in ((averaged, plain), (plain, averaged)):
        with pytest.raises(ValueError, match="give both the same q_average_steps"):
            target.set_parameters(source.get_parameters())


def test_the_batched_engine_refuses_it():
    with pytest.raises(ValueError, match="drop q_average_steps"):
        run_batch(
            dict(q_average_steps=10),
            starts=np.zeros((1, 1, 2)),
            seeds=np.zeros(1, dtype=np.int64),
            epsilon=0.1,
            test_points=np.zeros((1, 2)),
        )
