"""Defaults that scale with the number of inputs (issue 11): no default builds 7^d rules."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

from sb3_hfql import HFQL
from sb3_hfql.config import RULES_PER_INPUT, default_grid, default_regime, resolve_rule_base, scaled_default


class BoxEnv(gym.Env):
    """A d-input Box observation in [-1, 1]^d, 3 discrete actions, 20-step episodes."""

    def __init__(self, n_dims: int):
        self.observation_space = spaces.Box(-1.0, 1.0, shape=(n_dims,), dtype=np.float32)
        self.action_space = spaces.Discrete(3)
        self._t = 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._t = 0
        return self.observation_space.sample(), {}

    def step(self, action):
        self._t += 1
        obs = self.observation_space.sample()
        return obs, float(action == 1), False, self._t >= 20, {}


@pytest.mark.parametrize("n_dims", [1, 2])
def test_up_to_two_inputs_the_default_is_a_14_grid_with_lambda_traces(n_dims):
    model = HFQL(BoxEnv(n_dims), seed=0)
    assert (model.membership, model.max_rules, model.hierarchical) == ("triangular", None, False)
    assert model.n_rules == 14**n_dims and model.grid == 14  # stored resolved, so a save keeps it
    assert (model.trace_lambda, model.trace_kind, model.expansion_policy) == (
        0.95,
        "accumulating",
        "variance",
    )


@pytest.mark.parametrize(
    "kwargs, grid, n_rules",
    [
        (dict(variant="FQL"), 7, 49),  # the paper's FQL: its update, the grid before 0.3
        (dict(variant="QL"), 7, 49),
        (dict(variant="HFQL"), 2, 4),  # grown from 2 x 2 within the paper's 25 rules
        (dict(max_rules=100), 2, 4),
    ],
)
def test_up_to_two_inputs_a_variant_or_a_grown_rule_base_keeps_the_papers_update(kwargs, grid, n_rules):
    model = HFQL(BoxEnv(2), seed=0, **kwargs)
    assert (model.grid, model.n_rules, model.trace_lambda, model.trace_kind) == (
        grid,
        n_rules,
        0.0,
        "accumulating",
    )


def test_given_traces_and_grid_override_the_two_input_defaults():
    model = HFQL(BoxEnv(2), grid=7, trace_lambda=0.0, seed=0)
    assert (model.n_rules, model.trace_lambda) == (49, 0.0)
    assert HFQL(BoxEnv(2), variant="FQL", trace_lambda=0.9, seed=0).trace_lambda == 0.9


def test_the_regimes_of_the_scaled_defaults():
    assert default_regime(2, hierarchical=False) == "uniform"
    assert default_regime(1, hierarchical=False, variant="FQL") == "paper"
    assert default_regime(2, hierarchical=True) == "paper"
    assert default_regime(1, hierarchical=False, tabular=True) == "paper"
    assert default_regime(5, hierarchical=False, tabular=True) == "paper"  # MultiBinary(5): still a table
    assert default_regime(3, hierarchical=False) == "wide"
    assert scaled_default("trace_lambda", None, "uniform") == 0.95
    assert scaled_default("trace_lambda", 0.3, "uniform") == 0.3
    with pytest.raises(
        ValueError, match=r"regime must be one of \['uniform', 'paper', 'wide'\], got 'narrow'"
    ):
        scaled_default("trace_lambda", None, "narrow")


def test_a_model_saved_before_0_3_loads_with_the_grid_it_was_built_with(tmp_path):
    # 0.2 stored grid=None and built 7 x 7 from it; 0.3 resolves None to 14 x 14. The file below is
    # what 0.2 wrote: a 7 x 7 rule base and grid=None.
    model = HFQL(BoxEnv(2), grid=7, trace_lambda=0.0, seed=0)
    model.learn(300)
    model.grid = None
    model.save(tmp_path / "old.zip")
    loaded = HFQL.load(tmp_path / "old.zip", env=BoxEnv(2))
    assert (loaded.grid, loaded.n_rules, loaded.trace_lambda) == (7, 49, 0.0)
    obs = np.random.default_rng(0).uniform(-1, 1, (32, 2)).astype(np.float32)
    np.testing.assert_array_equal(
        loaded.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0]
    )
    loaded.save(tmp_path / "again.zip")  # now with the resolved grid
    assert HFQL.load(tmp_path / "again.zip", env=BoxEnv(2)).grid == 7


@pytest.mark.parametrize("n_dims", [3, 4, 6, 8, 10, 16])
def test_past_two_inputs_the_default_grows_a_crisp_rule_base_within_a_budget(n_dims):
    model = HFQL(BoxEnv(n_dims), seed=0)
    assert model.membership == "crisp" and model.hierarchical
    assert model.max_rules == RULES_PER_INPUT * n_dims
    assert model.n_rules <= model.max_rules
    # 2 sets per input while 2^d is at most a quarter of the budget, else a single cell
    assert model.n_rules == (2**n_dims if 4 * 2**n_dims <= model.max_rules else 1)
    model.learn(300)
    assert model.n_rules <= model.max_rules


def test_a_default_model_grows_one_input_at_a_time_and_learns():
    model = HFQL(BoxEnv(16), seed=0)  # v0.1 refused 10 inputs already: MemoryError, 21 GiB for 7^10
    assert model.n_rules == 1
    model.learn(2_000)
    assert 1 < model.n_rules <= model.max_rules
    assert model.expansion_settings.split_mode == 1  # "auto" splits the widest input past two inputs


@pytest.mark.parametrize(
    "variant, n_dims, membership, max_rules",
    [
        ("FQL", 4, "triangular", None),
        ("QL", 5, "crisp", None),
        ("HFQL", 2, "triangular", 25),  # the paper's smaller budget
        ("HQL", 2, "crisp", 25),
        ("HFQL", 4, "triangular", 2000),
    ],
)
def test_variants_resolve_the_auto_budget(variant, n_dims, membership, max_rules):
    model = HFQL(BoxEnv(n_dims), variant=variant, seed=0)
    assert (model.membership, model.max_rules) == (membership, max_rules)


@pytest.mark.parametrize("n_dims, grid", [(2, 14), (4, 7), (5, 5), (6, 4), (8, 2), (20, 2)])
def test_a_uniform_default_grid_stays_near_4096_rules(n_dims, grid):
    assert default_grid(n_dims, None) == grid


def test_uniform_fql_past_two_inputs_is_capped_not_7_to_the_d():
    model = HFQL(BoxEnv(6), variant="FQL", seed=0)
    assert model.n_rules == 4**6


def test_given_settings_are_kept():
    model = HFQL(BoxEnv(4), membership="triangular", grid=3, max_rules=200, seed=0)
    assert (model.membership, model.grid, model.max_rules, model.n_rules) == ("triangular", 3, 200, 81)
    assert resolve_rule_base(4, "triangular", None) == ("triangular", None)
    assert resolve_rule_base(4, None, None) == ("triangular", None)


def test_the_resolved_defaults_survive_save_and_load(tmp_path):
    model = HFQL(BoxEnv(5), seed=0)
    model.learn(200)
    model.save(tmp_path / "m.zip")
    loaded = HFQL.load(tmp_path / "m.zip", env=BoxEnv(5))
    assert (loaded.membership, loaded.max_rules, loaded.n_rules) == ("crisp", 2500, model.n_rules)


@pytest.mark.parametrize(
    "value, match",
    [
        ("many", r"max_rules must be a whole number, None or 'auto', got 'many'"),
        (-3, r"max_rules must be a whole number >= 0 \(the rule budget; None keeps a uniform grid\), got -3"),
        (2.5, r"max_rules must be a whole number >= 0 .*got 2.5"),
    ],
)
def test_bad_max_rules_names_the_choices(value, match):
    with pytest.raises(ValueError, match=match):
        HFQL(BoxEnv(3), max_rules=value)


def test_a_rule_base_past_the_memory_cap_is_refused_before_allocating(monkeypatch):
    monkeypatch.setenv("SB3_HFQL_MEMORY_LIMIT", str(50 * 1024**2))
    with pytest.raises(
        ValueError, match=r"the rule base would need .* above the limit of 50\.0 MiB; lower grid or"
    ):
        HFQL(BoxEnv(8), variant="FQL", grid=7, seed=0)  # 7^8 = 5.8 M rules
    with pytest.raises(ValueError, match=r"max_rules=10,000,000.*above the limit"):
        HFQL(BoxEnv(8), max_rules=10**7, seed=0)


def test_the_settings_table_is_the_signature():
    """config.SETTINGS holds HFQL's own arguments in signature order, with the signature's defaults,
    and the command line makes one --flag from each setting that has a flag."""
    import inspect

    from sb3_hfql import HFQL, cli
    from sb3_hfql.config import Q_INIT_DEFAULTS, SETTINGS, RuleBaseConfig, default_q_init

    parameters = inspect.signature(HFQL.__init__).parameters
    own = [name for name in parameters if name in {setting.name for setting in SETTINGS}]
    assert own == [setting.name for setting in SETTINGS]
    for setting in SETTINGS:
        assert parameters[setting.name].default == setting.default, setting.name
        assert f":param {setting.name}:" in (HFQL.__doc__ or ""), setting.name
    assert parameters["q_init"].default is None  # resolved by the observation space:
    assert RuleBaseConfig().q_init == default_q_init(None, tabular=False) == Q_INIT_DEFAULTS["continuous"]
    flags = {setting.name for setting in SETTINGS if setting.flag is not None}
    assert set(cli._HYPER_OPTIONS) == flags
    parser = cli.build_parser()
    train = parser._subparsers._group_actions[0].choices["train"]  # type: ignore[union-attr]
    options = {option for action in train._actions for option in action.option_strings}
    assert {"--" + name.replace("_", "-") for name in flags} <= options
