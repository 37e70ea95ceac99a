"""Tabular observations: Discrete, MultiDiscrete, MultiBinary and Tuples of them learn as QL tables.

Each space kind trains a contextual bandit (one step per episode, the rewarded action a function
of the state) to the right action in every state, predicts with SB3's shapes, saves, loads and
exports to the same model, names each rule's state, and refuses the settings a table cannot take.
"""

from __future__ import annotations

import itertools
import json

import gymnasium as gym
import numpy as np
import pytest
from conftest import SpacesEnv
from gymnasium import spaces
from stable_baselines3.common.env_util import make_vec_env

from sb3_hfql import HFQL
from sb3_hfql.files.export import describe_space, space_from_description, spaces_equal
from sb3_hfql.spaces import observation_rows, tabular_sizes

SPACES = {
    "Discrete": spaces.Discrete(5, start=2),
    "MultiDiscrete": spaces.MultiDiscrete([3, 2], start=[-1, 4]),
    "MultiBinary": spaces.MultiBinary(3),
    "MultiBinary2D": spaces.MultiBinary((2, 2)),
    "Tuple": spaces.Tuple((spaces.Discrete(3), spaces.Discrete(2, start=1))),
    "TupleMixed": spaces.Tuple((spaces.Discrete(2), spaces.MultiBinary(2))),
}


def every_observation(space: spaces.Space) -> list:
    """Every value of a tabular space, in the form its env returns."""
    if isinstance(space, spaces.Discrete):
        return [np.int64(space.start + i) for i in range(space.n)]
    if isinstance(space, spaces.MultiDiscrete):
        ranges = [range(s, s + n) for s, n in zip(space.start.ravel(), space.nvec.ravel(), strict=True)]
        return [np.array(v, dtype=space.dtype).reshape(space.shape) for v in itertools.product(*ranges)]
    if isinstance(space, spaces.MultiBinary):
        bits = itertools.product((0, 1), repeat=int(np.prod(space.shape)))
        return [np.array(v, dtype=np.int8).reshape(space.shape) for v in bits]
    assert isinstance(space, spaces.Tuple)
    return [tuple(v) for v in itertools.product(*(every_observation(c) for c in space.spaces))]


def rewarded_action(space: spaces.Space, observation) -> int:
    """The action the bandit rewards: the parity of the observation's values' sum."""
    return int(observation_rows(space, observation).sum()) % 2


class BanditEnv(gym.Env):
    """Episodes of one step: a random state of ``space``; reward 1 for the rewarded action, else 0."""

    action_space = spaces.Discrete(2)

    def __init__(self, space: spaces.Space):
        self.observation_space = space
        self.states = every_observation(space)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.state = self.states[int(self.np_random.integers(len(self.states)))]
        return self.state, {}

    def step(self, action):
        reward = float(int(action) == rewarded_action(self.observation_space, self.state))
        return self.state, reward, True, False, {}


def bandit_model(space: spaces.Space, n_envs: int = 1, steps: int = 3_000) -> HFQL:
    env = make_vec_env(lambda: BanditEnv(space), n_envs=n_envs, seed=0)
    model = HFQL(
        env,
        learning_rate=0.5,
        q_init=0.0,
        exploration_fraction=0.8,
        exploration_initial_eps=1.0,
        exploration_final_eps=0.05,
        seed=0,
    )
    return model.learn(steps)


@pytest.fixture(scope="module", params=sorted(SPACES))
def trained(request):
    space = SPACES[request.param]
    return space, bandit_model(space, n_envs=2)


def test_defaults_are_a_crisp_table_of_one_rule_per_state(trained):
    space, model = trained
    sizes = tabular_sizes(space)
    assert model.policy.layout.membership == "crisp"
    assert model.policy.layout.grid == sizes and model.n_rules == int(np.prod(sizes))
    assert model.max_rules is None and not model.hierarchical
    assert model.trace_lambda == 0.0  # one-step Q-learning, whatever the number of inputs


def test_learns_the_rewarded_action_in_every_state(trained):
    space, model = trained
    for observation in every_observation(space):
        action, _ = model.predict(observation, deterministic=True)
        assert int(action) == rewarded_action(space, observation), observation


def test_predict_has_sb3_shapes(trained):
    space, model = trained
    states = every_observation(space)
    single, _ = model.predict(states[0], deterministic=True)
    assert single.shape == ()  # one observation: the action without the batch axis, as SB3's DQN
    if isinstance(space, spaces.Tuple):  # a VecEnv's batch: one array per component
        batch = tuple(np.stack(parts) for parts in zip(*states, strict=True))
    else:
        batch = np.stack(states)
    actions, _ = model.predict(batch, deterministic=True)
    assert actions.shape == (len(states),)
    expected = [rewarded_action(space, s) for s in states]
    assert actions.tolist() == expected
    explored, _ = model.predict(batch, deterministic=False)
    assert explored.shape == (len(states),)


def test_rules_name_each_state(trained):
    space, model = trained
    rules = model.rules()
    states = {rule.state for rule in rules}
    assert len(rules) == model.n_rules == len(states)  # one rule per state, every state once
    expected = {tuple(int(v) for v in observation_rows(space, s)[0]) for s in every_observation(space)}
    assert states == expected
    text = str(rules)
    assert "a table: one rule per state" in text
    for rule in rules:
        row = np.array(rule.state, dtype=np.float64)
        if isinstance(space, spaces.Discrete):
            assert f"IF state is {rule.state[0]} THEN" in rule.text()
        else:
            assert rule.text().startswith(f"IF x0 is {rule.state[0]} AND x1 is {rule.state[1]}")
        if rule.visits > 20:  # the greedy action of a visited state is the rewarded one
            assert rule.greedy == int(row.sum()) % 2


def test_save_load_and_export_give_the_same_model(trained, tmp_path):
    space, model = trained
    states = every_observation(space)
    expected = [int(model.predict(s, deterministic=True)[0]) for s in states]
    model.save(tmp_path / "model.zip")
    loaded = HFQL.load(tmp_path / "model.zip")
    model.export(tmp_path / "export")
    imported = HFQL.from_export(tmp_path / "export")
    for other in (loaded, imported):
        assert spaces_equal(other.observation_space, space)
        assert other.policy.layout == model.policy.layout
        np.testing.assert_array_equal(other.policy.q.numpy(), model.policy.q.numpy())
        assert [int(other.predict(s, deterministic=True)[0]) for s in states] == expected
    document = json.loads((tmp_path / "export.json").read_text())
    assert document["observation_space"] == describe_space(space)
    # and it goes on learning after the load, on an env of the same space
    loaded.set_env(make_vec_env(lambda: BanditEnv(space), n_envs=2, seed=1))
    loaded.learn(50)


def test_tuple_predict_refuses_malformed_observations(trained):
    space, model = trained
    if not isinstance(space, spaces.Tuple):
        pytest.skip("Tuple observations only")
    with pytest.raises(ValueError, match=r"pass a tuple of 2 values"):
        model.predict((1,))
    with pytest.raises(ValueError, match="some components of the tuple are batched"):
        model.predict((np.array([0, 1]), every_observation(space)[0][1]))


@pytest.mark.parametrize(
    ("space", "observation", "message"),
    [
        (spaces.Discrete(5, start=2), 7, r"input 0 = 7 is not a value .* takes the whole numbers 2 to 6"),
        (spaces.Discrete(5, start=2), 1, r"input 0 = 1 is not a value"),
        (spaces.MultiDiscrete([3, 2]), np.array([1, 2]), r"input 1 = 2 is not a value .* 0 to 1"),
        (spaces.MultiBinary(2), np.array([0.5, 1.0]), r"input 0 = 0.5 is not a value"),
    ],
)
def test_predict_refuses_values_outside_the_space(space, observation, message):
    model = HFQL(SpacesEnv(space, spaces.Discrete(2)), seed=0)
    with pytest.raises(ValueError, match=message):
        model.predict(observation)


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        ({"membership": "triangular"}, r"membership='triangular' does not apply .* use 'crisp'"),
        ({"grid": 4}, r"grid=4 does not match .* take 16 values.* pass grid=16"),
        ({"grid": (4, 4)}, r"grid=\(4, 4\) does not match"),
        ({"max_rules": 64}, r"max_rules=64 does not apply .* drop max_rules"),
        ({"variant": "HQL"}, r"variant='HQL' does not apply .* use 'QL'"),
        ({"variant": "FQL"}, r"variant='FQL' does not apply"),
        (
            {"observation_bounds": (0, 15)},
            r"observation_bounds=\(0, 15\) does not apply .* drop observation_bounds",
        ),
    ],
)
def test_settings_a_table_cannot_take_are_refused(settings, message):
    with pytest.raises(ValueError, match=message):
        HFQL(gym.make("FrozenLake-v1"), **settings)


@pytest.mark.parametrize(
    "settings",
    [
        {},
        {"variant": "QL"},
        {"membership": "crisp", "grid": 16, "max_rules": None},
        {"observation_bounds": "auto"},
    ],
)
def test_settings_that_describe_the_table_are_accepted(settings):
    model = HFQL(gym.make("FrozenLake-v1"), **settings)
    assert model.policy.layout.grid == (16,) and model.policy.layout.membership == "crisp"


def test_a_table_over_the_memory_cap_is_refused_before_it_is_allocated():
    space = spaces.MultiDiscrete([1000] * 4)  # 10**12 states
    with pytest.raises(ValueError, match=r"1,000,000,000,000 initial rules.*above the limit"):
        HFQL(SpacesEnv(space, spaces.Discrete(2)))


def test_tuples_with_boxes_are_refused():
    box = spaces.Box(-1.0, 1.0, (2,))
    for space in (spaces.Tuple((box, box)), spaces.Tuple((spaces.Discrete(2), box))):
        with pytest.raises(ValueError, match=r"needs a 1-D Box observation space .* or a tabular one"):
            HFQL(SpacesEnv(space, spaces.Discrete(2)))


@pytest.mark.parametrize("name", sorted(SPACES))
def test_export_describes_the_space_and_reads_it_back(name):
    space = SPACES[name]
    description = json.loads(json.dumps(describe_space(space)))
    assert spaces_equal(space_from_description(description, "observation_space"), space)


@pytest.mark.parametrize(
    ("description", "message"),
    [
        (
            {"type": "MultiDiscrete", "nvec": [3, 0], "start": [0, 0], "shape": [2]},
            r"nvec must hold integers >= 1",
        ),
        ({"type": "MultiDiscrete", "nvec": [3], "start": [0, 0], "shape": [2]}, r"nvec must be a list of 2"),
        (
            {"type": "MultiDiscrete", "nvec": [3, 3], "shape": [2], "dtype": "float32"},
            r"dtype must be one of",
        ),
        (
            {"type": "MultiDiscrete", "nvec": [300], "start": [0], "shape": [1], "dtype": "int8"},
            "does not fit",
        ),
        ({"type": "MultiBinary", "shape": [10**9]}, r"more than 4096 entries"),
        ({"type": "MultiBinary", "shape": [2, -1]}, r"shape must be a list of positive integers"),
        ({"type": "Tuple", "spaces": []}, r"spaces must be a list of 1 to 4096"),
        ({"type": "Tuple", "spaces": [{"type": "Box"}]}, r"spaces\[0\] must describe a Discrete"),
        ({"type": "Tuple", "spaces": [{"type": "Tuple", "spaces": []}]}, r"spaces\[0\] must describe"),
        ({"type": "Dict"}, r"type must be 'Box', 'Discrete', 'MultiDiscrete', 'MultiBinary' or 'Tuple'"),
    ],
)
def test_export_refuses_malformed_space_descriptions(description, message):
    with pytest.raises(ValueError, match=message):
        space_from_description(description, "observation_space")


def test_blackjack_tuple_observations_train_and_name_their_inputs():
    model = HFQL(make_vec_env("Blackjack-v1", n_envs=2, seed=0), seed=0, q_init=0.0).learn(2_000)
    assert model.policy.layout.grid == (32, 11, 2)
    rules = model.rules(input_names=["player_sum", "dealer_card", "usable_ace"], sort_by="visits", top=1)
    assert rules[0].text().startswith(f"IF player_sum is {rules[0].state[0]} AND dealer_card is")
    assert rules[0].visits > 0


def test_ql_learns_the_optimal_path_on_frozen_lake_4x4():
    """FrozenLake-v1 4x4 without slipping: the greedy policy reaches the goal in 6 steps, the fewest."""
    model = HFQL(
        gym.make("FrozenLake-v1", is_slippery=False),
        learning_rate=0.5,
        gamma=0.95,
        q_init=1.0,  # optimistic (the largest return is 1): untried actions are tried
        exploration_fraction=0.0,
        exploration_final_eps=0.1,
        seed=0,
    ).learn(5_000)
    env = gym.make("FrozenLake-v1", is_slippery=False)
    observation, _ = env.reset(seed=0)
    total, steps, done = 0.0, 0, False
    while not done:
        action, _ = model.predict(observation, deterministic=True)
        observation, reward, terminated, truncated, _ = env.step(int(action))
        total, steps, done = total + float(reward), steps + 1, terminated or truncated
    assert total == 1.0 and steps == 6
    rules = {rule.state[0]: rule for rule in model.rules()}
    assert rules[15 - 1].action_label == "action 2"  # next to the goal (state 15): move right


def test_q_init_defaults_to_1_over_a_table_and_to_100_over_continuous_inputs(tmp_path):
    table = HFQL("FrozenLake-v1", seed=0)
    assert table.q_init == 1.0 and float(table.policy.q.max()) == 1.0
    assert HFQL("MountainCarContinuous-v0", seed=0).q_init == 100.0
    assert HFQL("FrozenLake-v1", q_init=100.0, seed=0).q_init == 100.0  # given: kept
    table.save(tmp_path / "table.zip")
    assert HFQL.load(tmp_path / "table.zip").q_init == 1.0  # saved resolved


def test_defaults_walk_the_cliff_path_in_20k_steps():
    """CliffWalking-v1 (-1 a step, 200-step episodes) with nothing set: the 13-step path along the
    cliff. With q starting at 100 the greedy policy still avoided the goal after 100k steps."""
    env = gym.make("CliffWalking-v1", max_episode_steps=200)
    model = HFQL(env, seed=0).learn(20_000)
    observation, _ = env.reset(seed=1)
    total, done = 0.0, False
    while not done:
        observation, reward, terminated, truncated, _ = env.step(
            int(model.predict(observation, deterministic=True)[0])
        )
        total, done = total + float(reward), terminated or truncated
    assert total == -13.0


def test_rules_written_by_hand_name_the_states_as_rules_prints_them():
    spec = {
        "membership": "crisp",
        "grid": 16,
        "rules": ["IF state is 14 THEN action 2", "IF state is 0 THEN 1"],
    }
    model = HFQL.from_rules(gym.make("FrozenLake-v1"), spec)
    assert (
        int(model.predict(14, deterministic=True)[0]) == 2
        and int(model.predict(0, deterministic=True)[0]) == 1
    )
    text = {rule.state[0]: rule.text() for rule in model.rules()}
    assert text[14].startswith("IF state is 14 THEN action 2")


def test_plots_of_a_table_take_its_values():
    """The 2-D slices of sb3_hfql.plotting walk a table's values (a linspace would ask for states
    between them, which predict refuses)."""
    pytest.importorskip("matplotlib")
    from sb3_hfql import plotting

    model = bandit_model(spaces.MultiDiscrete([3, 4, 2]), steps=200)
    for plot in (plotting.plot_value, plotting.plot_policy, plotting.plot_partition):
        assert plot(model) is not None
    _, point, xs, ys, _ = plotting._slice(model.policy, (0, 1), None, ("x0", "x1", "x2"), 50)
    assert xs.tolist() == [0, 1, 2] and ys.tolist() == [0, 1, 2, 3] and point[2] == 0.0


def test_sb3_evaluate_policy_runs_on_a_tuple_vec_env():
    from stable_baselines3.common.evaluation import evaluate_policy

    model = HFQL(make_vec_env("Blackjack-v1", n_envs=2, seed=0), seed=0, q_init=0.0).learn(500)
    mean, _ = evaluate_policy(model, make_vec_env("Blackjack-v1", n_envs=2, seed=1), n_eval_episodes=10)
    assert -1.0 <= mean <= 1.0
