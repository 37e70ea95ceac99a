"""Readable rules (sb3_hfql.rules), pickle-free export/import and hand-written rule bases."""

from __future__ import annotations

import json
import pickle

import gymnasium as gym
import numpy as np
import pytest

import sb3_hfql  # noqa: F401
from sb3_hfql import HFQL
from sb3_hfql.rules import default_words, set_label
from sb3_hfql.rules.spec import load_rule_spec, resolve_rule_spec
from tests.crafting import export_arrays, resign, rewrite_npz

PAPER_MC = "sb3_hfql/PaperMountainCar-v0"


# -- fixtures -------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def crisp_discrete():
    model = HFQL("MountainCar-v0", membership="crisp", grid=5, q_init=0.0, seed=1)
    return model.learn(1500)


def _obs(space, n=1000, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(space.low, space.high, size=(n, space.shape[0])).astype(space.dtype)


# -- rules ------------------------------------------------------------------------------------------
def test_rules_lists_alive_rules_with_data(grown):
    rules = grown.rules()
    assert len(rules) == rules.n_rules == grown.n_rules
    alive = np.flatnonzero(grown.policy.alive.numpy() == 1)
    assert sorted(r.index for r in rules) == alive.tolist()
    low, high = grown.policy.obs_low.numpy(), grown.policy.obs_high.numpy()
    for rule in rules:
        assert len(rule.sets) == 2 and len(rule.q) == 3
        assert rule.greedy == int(np.argmax(rule.q))
        assert rule.action == tuple(grown.policy.candidate_actions.numpy()[rule.greedy])
        for k, s in enumerate(rule.sets):
            assert low[k] <= s.low <= s.centre <= s.high <= high[k]
        assert rule.weight > 0
    assert any(s.depth > 0 for r in rules for s in r.sets)  # grown rules are finer
    assert any("/" in s.label for r in rules for s in r.sets)  # half-way between two root sets


def test_rules_of_a_grown_crisp_discrete_base():
    model = HFQL(
        "MountainCar-v0",
        variant="HQL",
        grid=2,
        max_rules=12,
        expansion_policy="td_error",
        min_samples=5,
        seed=0,
    ).learn(1500)
    assert model.n_rules > 4
    rules = model.rules(action_names=["left", "none", "right"])
    labels = {s.label for r in rules for s in r.sets}
    assert labels & {"LOW-", "LOW+", "HIGH-", "HIGH+", "NEGATIVE-", "NEGATIVE+", "POSITIVE-", "POSITIVE+"}
    for r in rules:  # crisp cells of one rule base tile the box: their areas add up
        assert r.action_label in ("left", "none", "right")
    area = sum(np.prod([s.high - s.low for s in r.sets]) for r in rules)
    assert area == pytest.approx(1.8 * 0.14)


def test_rules_sorting_filtering_and_names(grown):
    by_visits = grown.rules(sort_by="visits")
    visits = [r.visits for r in by_visits]
    assert visits == sorted(visits, reverse=True)
    top = grown.rules(sort_by="visits", top=5, input_names=["position", "velocity"], action_names=["push"])
    assert [r.index for r in top] == [r.index for r in by_visits[:5]]
    text = str(top)
    assert "showing 5 of" in text
    line = text.splitlines()[-1]
    assert (
        line.split()[1] == "IF" and " AND velocity is " in line and "THEN push " in line and "visits" in line
    )
    busy = grown.rules(min_visits=100)
    assert busy and all(r.visits >= 100 for r in busy)
    md = top.to_markdown()
    table = [row for row in md.splitlines() if row.startswith("|")]
    assert len(table) == 2 + 5 and "IF position" in table[0] and "THEN" in table[0]


def test_rules_labels_uniform_and_override(crisp_discrete):
    rules = crisp_discrete.rules(action_names=["left", "none", "right"])
    assert {s.label for r in rules for s in r.sets[:1]} == set(default_words(5, -1.2, 0.6))
    first = rules[0]
    assert first.sets[0].label == "VERY-LOW" and first.sets[1].label == "NEGATIVE-LARGE"
    assert first.action_label in ("left", "none", "right")
    custom = crisp_discrete.rules(
        input_names=["position", "velocity"], labels={"position": ["A", "B", "C", "D", "E"], 1: list("VWXYZ")}
    )
    assert custom[0].text().startswith("IF position is A AND velocity is V THEN action ")
    numeric = crisp_discrete.rules(label_style="numeric")
    assert numeric[0].sets[0].label.startswith("≈ ")


def test_rule_errors(grown):
    with pytest.raises(ValueError, match="input_names"):
        grown.rules(input_names=["only-one"])
    with pytest.raises(ValueError, match="labels"):
        grown.rules(labels={"x0": ["A", "B"]})
    with pytest.raises(ValueError, match="not an input"):
        grown.rules(labels={"speed": ["A", "B", "C"]})
    with pytest.raises(ValueError, match="sort_by"):
        grown.rules(sort_by="size")
    with pytest.raises(ValueError, match="action_names"):
        grown.rules(action_names=["a", "b"])


def test_set_label_positions():
    words = ("LOW", "MEDIUM", "HIGH")
    assert set_label(1.0, 0, words, 0.0) == "MEDIUM"
    assert set_label(0.5, 1, words, 0.0) == "LOW/MEDIUM"
    assert set_label(0.25, 2, words, 0.0) == "LOW+"
    assert set_label(1.75, 2, words, 0.0) == "HIGH-"
    assert set_label(0.125, 3, words, -0.53) == "≈ -0.53"
    assert set_label(1.0, 0, None, 0.25) == "≈ 0.25"
    assert default_words(3, -1.0, 1.0) == ("NEGATIVE", "ZERO", "POSITIVE")
    assert default_words(12, 0.0, 1.0) is None


def test_rules_box_multi_dim_and_grown_labels():
    from tests.conftest import Point2DEnv

    model = HFQL(Point2DEnv(), grid=3, seed=0)
    rules = model.rules(action_names=["dx", "dy"])
    assert len(rules) == 9
    assert rules[0].action_label.startswith("dx ") and " AND dy " in rules[0].action_label
    assert "(9 rules)" not in str(rules)


# -- export / import ------------------------------------------------------------------------------
def test_export_roundtrip_box_hierarchical(grown, tmp_path):
    json_path, npz_path = grown.export(tmp_path / "model")
    assert json_path.name == "model.json" and npz_path.name == "model.npz"
    document = json.loads(json_path.read_text())
    assert document["format_version"] == 2 and len(document["checksum"]) == 64
    assert len(document["export_id"]) == 32
    assert document["observation_space"]["type"] == "Box" and document["action_space"]["shape"] == [1]
    assert set(document["arrays"]) == set(grown.policy.state_dict())
    with np.load(npz_path, allow_pickle=False) as data:
        assert set(data.files) == {*grown.policy.state_dict(), "export_id"}
        assert bytes(data["export_id"]).hex() == document["export_id"]

    loaded = HFQL.from_export(tmp_path / "model.json")
    obs = _obs(grown.observation_space, 2000)
    np.testing.assert_array_equal(
        grown.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0]
    )
    for name, tensor in grown.policy.state_dict().items():
        np.testing.assert_array_equal(tensor.numpy(), loaded.policy.state_dict()[name].numpy(), err_msg=name)
    assert loaded.num_timesteps == grown.num_timesteps and loaded.n_rules == grown.n_rules
    assert loaded.max_rules == 30 and loaded.expansion_policy == "td_error"
    # The rng state travels too: stochastic predictions agree step by step.
    a = [grown.predict(obs[:50], deterministic=False)[0] for _ in range(3)]
    b = [loaded.predict(obs[:50], deterministic=False)[0] for _ in range(3)]
    np.testing.assert_array_equal(np.array(a), np.array(b))
    # and learning continues from the import.
    loaded.set_env(gym.make(PAPER_MC, max_episode_steps=200))
    loaded.learn(300, reset_num_timesteps=False)
    assert loaded.num_timesteps == grown.num_timesteps + 300


def test_export_roundtrip_discrete_with_env(crisp_discrete, tmp_path):
    crisp_discrete.export(tmp_path / "mc")
    loaded = HFQL.from_export(tmp_path / "mc.npz", env=gym.make("MountainCar-v0"))
    obs = _obs(crisp_discrete.observation_space)
    np.testing.assert_array_equal(
        crisp_discrete.predict(obs, deterministic=True)[0], loaded.predict(obs, deterministic=True)[0]
    )
    loaded.learn(200)
    with pytest.raises(ValueError, match="spaces"):
        HFQL.from_export(tmp_path / "mc", env=gym.make("MountainCarContinuous-v0"))


def test_import_unpickles_nothing(crisp_discrete, tmp_path, monkeypatch):
    crisp_discrete.export(tmp_path / "mc")

    def forbidden(*args, **kwargs):
        raise AssertionError("unpickling during from_export")

    monkeypatch.setattr(pickle, "load", forbidden)
    monkeypatch.setattr(pickle, "loads", forbidden)
    monkeypatch.setattr(pickle, "Unpickler", forbidden)
    HFQL.from_export(tmp_path / "mc")


@pytest.fixture()
def exported(grown, tmp_path):
    json_path, npz_path = grown.export(tmp_path / "m")
    return json_path, npz_path


def test_tampered_json_is_rejected(exported):
    json_path, _ = exported
    document = json.loads(json_path.read_text())
    document["hyperparameters"]["gamma"] = 0.5
    json_path.write_text(json.dumps(document))
    with pytest.raises(ValueError, match="checksum mismatch"):
        HFQL.from_export(json_path)


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda a: a.update(q=a["q"][:-1]), "shape"),
        (lambda a: a.update(q=a["q"].astype(np.float32)), "dtype"),
        (lambda a: a["q"].__setitem__((0, 0), np.nan), "breaks .all floats finite.: nan at index \\[0, 0\\]"),
        (lambda a: a["child_index"].__setitem__(0, 10**6), "child_index"),
        (lambda a: a["counts"].__setitem__(0, 10**6), "nodes"),
        (lambda a: a["alive"].__setitem__(-1, 1), "alive"),
        (lambda a: a.pop("rule_stats"), r"missing \[.rule_stats.\]"),
        (lambda a: a["obs_low"].__setitem__(0, -5.0), "equal to the policy.s own"),
    ],
)
def test_tampered_arrays_are_rejected(exported, change, message):
    json_path, npz_path = exported
    arrays = export_arrays(npz_path)
    change(arrays)
    resign(json_path, npz_path, arrays)
    with pytest.raises(ValueError, match=message):
        HFQL.from_export(json_path)


def test_edited_array_without_manifest_update_is_rejected(exported):
    json_path, npz_path = exported
    arrays = export_arrays(npz_path)
    arrays["q"][0, 0] += 1.0
    rewrite_npz(npz_path, arrays)
    with pytest.raises(ValueError, match="sha256"):
        HFQL.from_export(json_path)


def test_truncated_and_foreign_files_are_rejected(exported, tmp_path):
    json_path, npz_path = exported
    blob = npz_path.read_bytes()
    npz_path.write_bytes(blob[: len(blob) // 2])
    with pytest.raises(ValueError, match="truncated"):
        HFQL.from_export(json_path)
    npz_path.write_bytes(blob)
    text = json_path.read_text()
    json_path.write_text(text[: len(text) // 2])
    with pytest.raises(ValueError, match="not valid JSON"):
        HFQL.from_export(json_path)
    json_path.write_text(text)
    # object arrays (which need pickle) are refused
    arrays = export_arrays(npz_path)
    arrays["q"] = np.array([{"evil": 1}], dtype=object)
    rewrite_npz(npz_path, arrays)
    with pytest.raises(ValueError, match="pickle|manifest|dtype|declares"):
        HFQL.from_export(json_path)
    with pytest.raises(FileNotFoundError):
        HFQL.from_export(tmp_path / "missing")
    document = json.loads(text)
    document["format_version"] = 99
    json_path.write_text(json.dumps(document))
    with pytest.raises(ValueError, match="format version"):
        HFQL.from_export(json_path)


def test_verify_checksum_false_still_validates(exported):
    json_path, npz_path = exported
    document = json.loads(json_path.read_text())
    document["hyperparameters"]["learning_rate"] = 0.05
    json_path.write_text(json.dumps(document))
    model = HFQL.from_export(json_path, verify_checksum=False)
    assert model.learning_rate == 0.05
    document["hyperparameters"]["grid"] = [4, 4]
    json_path.write_text(json.dumps(document))
    with pytest.raises(ValueError, match="shape|disagrees"):
        HFQL.from_export(json_path, verify_checksum=False)


# -- hand-written rules ------------------------------------------------------------------------------
SPEC = {
    "grid": [5, 5],
    "inputs": [
        {"name": "position", "labels": ["FAR-LEFT", "LEFT", "MIDDLE", "RIGHT", "FAR-RIGHT"]},
        "velocity",
    ],
    "default": 1,
    "rules": [
        {"if": {"velocity": ["NEGATIVE-LARGE", "NEGATIVE-SMALL"]}, "then": -1},
        {"if": {"position": "MIDDLE", "velocity": 2}, "then": 0},
        "IF position is FAR-RIGHT AND velocity is ZERO THEN -1",
    ],
}


def test_from_rules_makes_the_written_actions_greedy():
    model = HFQL.from_rules(PAPER_MC, SPEC, seed=0)
    rules = model.rules(input_names=["position", "velocity"])
    table = {(r.sets[0].centre, r.sets[1].centre): r.action[0] for r in rules}
    assert len(table) == 25
    expected = resolve_rule_spec(SPEC, model.policy)
    centres = model.policy.candidate_actions.numpy()[:, 0]
    assert [r.action[0] for r in rules] == centres[expected].tolist()
    by_index = {r.index: r for r in rules}
    assert by_index[0].action == (-1.0,) and by_index[2].action == (
        1.0,
    )  # velocity NL -> -1, ZERO -> default 1
    assert by_index[12].action == (0.0,) and by_index[22].action == (-1.0,)
    # At a rule centre only that rule is active: the model acts as written.
    low, high = model.policy.obs_low.numpy(), model.policy.obs_high.numpy()
    node = np.array([[low[0] + 0.5 * (high[0] - low[0]), low[1] + 0.5 * (high[1] - low[1])]])
    assert model.predict(node, deterministic=True)[0][0, 0] == 0.0
    model.set_env(gym.make(PAPER_MC, max_episode_steps=100))
    model.learn(200)


def test_from_rules_table_yaml_and_discrete(tmp_path):
    spec = tmp_path / "rules.yml"
    spec.write_text(
        "membership: crisp\ngrid: 3\naction_names: [left, none, right]\nmargin: 2\n"
        "table:\n  - [left, none, right]\n  - [left, none, right]\n  - [0, 1, 2]\n"
        "hyperparameters: {q_init: 0.0}\n"
    )
    model = HFQL.from_rules("MountainCar-v0", str(spec))
    q = model.policy.q.numpy()
    assert q.max() == 2.0 and np.argmax(q, axis=1).tolist() == [0, 1, 2] * 3
    assert load_rule_spec("grid: 3\n")["grid"] == 3


@pytest.mark.parametrize(
    "spec, message",
    [
        ({"grid": [5, 5], "colour": 1}, "unknown keys"),
        ({"grid": [5, 5], "rules": [{"if": {"speed": "LOW"}, "then": 1}]}, "not an input"),
        ({"grid": [5, 5], "rules": [{"if": {"x0": "HUGE"}, "then": 1}]}, "not a set"),
        ({"grid": [5, 5], "rules": [{"if": {"x0": 7}, "then": 1}]}, "outside"),
        ({"grid": [5, 5], "rules": [{"if": {"x0": 1}, "then": 0.5}]}, "not a candidate"),
        ({"grid": [5, 5], "rules": [{"if": {"x0": 1}}]}, "'if' and 'then'"),
        ({"grid": [5, 5], "rules": ["IF x0 LOW THEN 1"]}, "cannot read"),
        ({"grid": [5, 5], "table": [[1, 1]]}, "table"),
        ({"grid": [5, 5], "margin": -1}, "margin"),
        ({"inputs": ["a", "b"]}, "grid"),
        ({"grid": [5, 5], "inputs": [{"name": "a", "labels": ["X", "Y"]}, "b"]}, "labels"),
        ("grid: [5, 5\n", "YAML"),
    ],
)
def test_rule_spec_errors(spec, message):
    with pytest.raises(ValueError, match=message):
        HFQL.from_rules(PAPER_MC, spec)


def test_rule_spec_conflicts_and_missing_file(tmp_path):
    with pytest.raises(ValueError, match="conflicts"):
        HFQL.from_rules(PAPER_MC, {"grid": [5, 5], "membership": "crisp"}, membership="triangular")
    with pytest.raises(FileNotFoundError):
        HFQL.from_rules(PAPER_MC, str(tmp_path / "nope.yml"))
