"""Hand-written rule bases: the rule-spec language of ``HFQL.from_rules``.

``HFQL.from_rules(env, spec)`` / ``rules_from_spec(spec, env)`` starts learning from rules an
engineer wrote for a uniform grid: a dict, or a YAML/JSON file or string such as::

    membership: triangular          # or crisp (a table); default triangular
    grid: [5, 5]                    # sets per input (optional when every input lists labels)
    inputs:                         # optional: names, and words for the sets
      - name: position
        labels: [FAR-LEFT, LEFT, MIDDLE, RIGHT, FAR-RIGHT]
      - velocity                    # a bare name keeps the automatic words (see sb3_hfql.rules)
    action_names: [left, none, right]   # optional names of Discrete actions
    default: 0                      # optional: the action of every rule not listed
    margin: 1.0                     # how far the chosen action's q starts above the others
    hyperparameters: {max_rules: 40}    # optional HFQL arguments (keyword arguments win)
    rules:                          # later entries override earlier ones
      - if: {velocity: NEGATIVE-LARGE}          # inputs not named match every set
        then: -1
      - if: {position: [LEFT, MIDDLE], velocity: 2}   # a word, an index, a list, or "any"
        then: 1
      - IF position is FAR-RIGHT AND velocity is ZERO THEN 0   # the text form of model.rules()
    table:                          # or: one action per grid node, first input = outer axis
      - [-1, -1, 1, 1, 1]
      - ...

An action is a candidate value (Box; a list for several dimensions; it must be one of the
candidate action centres) or a Discrete action (its index or its name). Each listed rule's q
row starts at ``q_init`` with the chosen action at ``q_init + margin``, so that action is
greedy; rules left out start with equal q (no preference).
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from sb3_hfql.files.safe_yaml import load_yaml, read_yaml_file
from sb3_hfql.rules.extract import default_input_names, root_labels
from sb3_hfql.rules.text import parse_rule

MAX_SPEC_BYTES = 1_000_000
_SPEC_KEYS = {
    "membership",
    "grid",
    "inputs",
    "action_names",
    "default",
    "margin",
    "rules",
    "table",
    "hyperparameters",
}


def load_rule_spec(spec: Any) -> dict:
    """A rule spec as a dict: from a dict, a .yml/.yaml/.json path, or YAML/JSON text."""
    if isinstance(spec, Mapping):
        return dict(spec)
    if isinstance(spec, (str, os.PathLike)):
        text = str(spec)
        what = "the rule spec"
        if text.endswith((".yml", ".yaml", ".json")):
            path = Path(text)
            loaded = read_yaml_file(path, what=f"rule spec file {path}", max_bytes=MAX_SPEC_BYTES)
        else:
            loaded = load_yaml(text, what=what, max_bytes=MAX_SPEC_BYTES)
        if not isinstance(loaded, Mapping):
            raise ValueError("the rule spec must be a mapping with keys such as grid, inputs and rules")
        return dict(loaded)
    raise ValueError(f"a rule spec must be a dict or a YAML/JSON file or text, got {type(spec).__name__}")


def _spec_inputs(spec: Mapping) -> tuple[list[str | None], list[list[str] | None]]:
    inputs = spec.get("inputs")
    if inputs is None:
        return [], []
    if not isinstance(inputs, list):
        raise ValueError("rule spec 'inputs' must be a list of names or of {name, labels}")
    names: list[str | None] = []
    words: list[list[str] | None] = []
    for k, entry in enumerate(inputs):
        if isinstance(entry, str):
            names.append(entry)
            words.append(None)
        elif isinstance(entry, Mapping):
            extra = set(entry) - {"name", "labels"}
            if extra:
                raise ValueError(f"rule spec inputs[{k}] has unknown keys {sorted(extra)} (use name, labels)")
            labels = entry.get("labels")
            if labels is not None and (
                not isinstance(labels, list) or not labels or not all(isinstance(w, str) for w in labels)
            ):
                raise ValueError(f"rule spec inputs[{k}].labels must be a list of words")
            if labels is not None and len(set(labels)) != len(labels):
                raise ValueError(f"rule spec inputs[{k}].labels repeats a word: {labels}")
            name = entry.get("name")
            if name is not None and not isinstance(name, str):
                raise ValueError(f"rule spec inputs[{k}].name must be a string")
            names.append(name)
            words.append(labels)
        else:
            raise ValueError(f"rule spec inputs[{k}] must be a name or a mapping, got {entry!r}")
    return names, words


def spec_layout(spec: Mapping) -> tuple[str, tuple[int, ...] | None]:
    """The membership and grid a rule spec asks for (grid None: one int per input is unknown yet)."""
    unknown = sorted(set(spec) - _SPEC_KEYS)
    if unknown:
        raise ValueError(f"rule spec has unknown keys {unknown}; known keys are {sorted(_SPEC_KEYS)}")
    membership = spec.get("membership", "triangular")
    if membership not in ("triangular", "crisp"):
        raise ValueError(f"rule spec 'membership' must be 'triangular' or 'crisp', got {membership!r}")
    grid = spec.get("grid")
    _, words = _spec_inputs(spec)
    if grid is None:
        if words and all(w is not None for w in words):
            return membership, tuple(len(w) for w in words)  # type: ignore[arg-type]
        return membership, None
    if isinstance(grid, int) and not isinstance(grid, bool):
        if words:
            return membership, (grid,) * len(words)
        return membership, None if grid is None else (grid,)
    if not isinstance(grid, list) or not all(isinstance(g, int) and not isinstance(g, bool) for g in grid):
        raise ValueError(f"rule spec 'grid' must be an integer or a list of integers, got {grid!r}")
    for k, w in enumerate(words):
        if w is not None and k < len(grid) and len(w) != grid[k]:
            raise ValueError(f"rule spec inputs[{k}] lists {len(w)} labels but grid[{k}] = {grid[k]}")
    return membership, tuple(grid)


def _resolve_action(value: Any, policy, action_names: list[str] | None, where: str) -> int:
    centres = np.asarray(policy.centres_np)
    if policy.discrete:
        names = action_names or []
        if isinstance(value, str):
            text = value.strip()
            if text in names:
                return names.index(text)
            match = re.fullmatch(r"(?:action\s+)?(-?\d+)", text)
            if match is None:
                raise ValueError(f"{where}: unknown action {value!r}; actions are {names or 'their indices'}")
            value = int(match.group(1))
        if isinstance(value, bool) or not isinstance(value, (int, float)) or float(value) != int(value):
            raise ValueError(
                f"{where}: a Discrete action must be an integer or an action name, got {value!r}"
            )
        j = int(value) - int(policy.action_space.start)
        if not 0 <= j < centres.shape[0]:
            raise ValueError(f"{where}: action {value} is outside the action space {policy.action_space}")
        return j
    if isinstance(value, str):
        values = _box_values(value, centres.shape[1], where)
    elif isinstance(value, (int, float)) and not isinstance(value, bool):
        values = [float(value)]
    elif isinstance(value, list) and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) for v in value
    ):
        values = [float(v) for v in value]
    else:
        raise ValueError(f"{where}: a Box action must be a number or a list of numbers, got {value!r}")
    if len(values) != centres.shape[1]:
        raise ValueError(
            f"{where}: action {value!r} needs {centres.shape[1]} value(s), one per action dimension"
        )
    span = np.maximum(np.asarray(policy.action_space.high) - np.asarray(policy.action_space.low), 1e-12)
    hits = np.flatnonzero((np.abs(centres - np.asarray(values)) <= 1e-6 * span).all(axis=1))
    if hits.size == 0:
        listed = ", ".join(str([float(f"{v:.6g}") for v in row]) for row in centres)
        raise ValueError(
            f"{where}: {values} is not a candidate action; candidates are {listed} "
            f"(set action_centres to include it)"
        )
    return int(hits[0])


def _box_values(text: str, dim: int, where: str) -> list[float]:
    """The values of a Box consequent: ``-1``, ``push -1``, ``speed 1 AND turn -1`` or ``1, -1``."""
    groups: list[list[str]] = [[]]
    for token in text.replace(",", " ").split():
        if token.upper() == "AND":
            groups.append([])
        else:
            groups[-1].append(token)
    if len(groups) == 1 and dim > 1:  # "1 -1": one number per dimension
        groups = [[token] for token in groups[0]]
    values = []
    for group in groups:
        try:
            value = float(group[-1]) if group else math.nan
        except ValueError:
            value = math.nan
        if not math.isfinite(value):
            raise ValueError(
                f"{where}: cannot read the action {text[:60]!r}; write a number per action dimension, "
                f"e.g. 'push -1' or 'speed 1 AND turn -1'"
            )
        values.append(value)
    return values


def resolve_rule_spec(spec: Any, policy) -> np.ndarray:
    """Per root rule of ``policy``, the candidate index the spec chooses (-1: left free)."""
    spec = load_rule_spec(spec)
    membership, grid = spec_layout(spec)
    n_dims = policy.layout.n_dims
    if membership != policy.membership:
        raise ValueError(f"rule spec is {membership} but the model is {policy.membership}")
    if grid is not None and len(grid) == 1 and n_dims > 1 and spec.get("inputs") is None:
        grid = grid * n_dims
    if grid is not None and tuple(grid) != tuple(policy.grid):
        raise ValueError(f"rule spec grid {list(grid)} differs from the model's grid {list(policy.grid)}")
    grid = tuple(policy.grid)
    names, words = _spec_inputs(spec)
    # A model reading (cos, sin) pairs as angles (angle_inputs; the default detects them) has fewer
    # inputs than its observation: say how to write a spec over the raw ones.
    angles = (
        " (the model reads its (cos, sin) pairs as angles, angle_inputs; build it with "
        "angle_inputs=None to name the observation's raw inputs)"
        if getattr(policy, "angle_pairs", ())
        else ""
    )
    if names and len(names) != n_dims:
        raise ValueError(f"rule spec lists {len(names)} inputs but the observation has {n_dims}")
    defaults = default_input_names(policy, n_dims)  # x0, x1, ...; a Discrete observation's: state
    names = [n if n is not None else defaults[k] for k, n in enumerate(names)] or list(defaults)
    if len(set(names)) != len(names):
        raise ValueError(f"rule spec input names must be distinct, got {names}")
    words = words or [None] * n_dims
    printed = root_labels(policy)  # the labels model.rules() prints for the initial sets
    vocab = [tuple(w) if w is not None else printed[k] for k, w in enumerate(words)]
    action_names = spec.get("action_names")
    if action_names is not None and (
        not isinstance(action_names, list) or not all(isinstance(a, str) for a in action_names)
    ):
        raise ValueError("rule spec 'action_names' must be a list of strings")
    if action_names is not None and policy.discrete and len(action_names) != policy.n_actions:
        raise ValueError(
            f"rule spec names {len(action_names)} actions but the action space has {policy.n_actions}"
        )

    def set_indices(k: int, value: Any, where: str) -> list[int]:
        if isinstance(value, list):
            if not value:
                raise ValueError(f"{where}: an empty list of sets for {names[k]!r}")
            return sorted({i for v in value for i in set_indices(k, v, where)})
        if isinstance(value, str):
            if value.lower() in ("any", "*"):
                return list(range(grid[k]))
            if value in vocab[k]:
                return [vocab[k].index(value)]
            if value.isdigit() and len(value) < 10:
                value = int(value)
            else:
                known = f"{list(vocab[k])} or indices 0..{grid[k] - 1}"
                raise ValueError(
                    f"{where}: {value[:60]!r} is not a set of {names[k]!r}; its sets are {known}"
                )
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{where}: a set must be a word, an index or a list, got {value!r}")
        if not 0 <= value < grid[k]:
            raise ValueError(f"{where}: set index {value} of {names[k]!r} is outside 0..{grid[k] - 1}")
        return [value]

    shape = grid
    chosen = np.full(shape, -1, dtype=np.int64)
    if "default" in spec:
        chosen[...] = _resolve_action(spec["default"], policy, action_names, "rule spec 'default'")
    table = spec.get("table")
    if table is not None:
        try:
            cells = np.empty(shape, dtype=object)
            flat = np.array(table, dtype=object)
            ok = flat.shape[: len(shape)] == shape
        except ValueError:
            ok = False
        expected_depth = len(shape) + (0 if policy.discrete or policy.centres_np.shape[1] == 1 else 1)
        if not ok or flat.ndim != expected_depth:
            raise ValueError(
                f"rule spec 'table' must be nested lists of shape {list(shape)} (one action per rule)"
            )
        for index in np.ndindex(*shape):
            cell = flat[index]
            cell = cell.tolist() if isinstance(cell, np.ndarray) else cell
            cells[index] = _resolve_action(cell, policy, action_names, f"rule spec table{list(index)}")
        chosen[...] = cells.astype(np.int64)
    rules = spec.get("rules") or []
    if not isinstance(rules, list):
        raise ValueError("rule spec 'rules' must be a list")
    for n, rule in enumerate(rules):
        where = f"rule spec rules[{n}]"
        if isinstance(rule, str):
            try:
                parsed = parse_rule(rule)
            except ValueError as error:
                raise ValueError(f"{where}: {error}") from None
            condition: dict[str, Any] = dict(parsed.conditions)
            then: Any = parsed.consequent
        elif isinstance(rule, Mapping):
            extra = set(rule) - {"if", "then"}
            if extra or "then" not in rule:
                raise ValueError(f"{where} must have the keys 'if' and 'then' (got {sorted(rule)})")
            condition = rule.get("if") or {}
            if not isinstance(condition, Mapping):
                raise ValueError(f"{where}: 'if' must map input names to sets")
            then = rule["then"]
        else:
            raise ValueError(f"{where} must be a mapping with 'if'/'then' or an 'IF ... THEN ...' string")
        axes: list[list[int]] = [list(range(grid[k])) for k in range(n_dims)]
        for key, value in condition.items():
            if isinstance(key, int) and not isinstance(key, bool) and 0 <= key < n_dims:
                k = key
            elif key in names:
                k = names.index(key)
            else:
                raise ValueError(f"{where}: {key!r} is not an input; inputs are {names}{angles}")
            axes[k] = set_indices(k, value, where)
        j = _resolve_action(then, policy, action_names, where)
        chosen[np.ix_(*axes)] = j
    return chosen.reshape(-1)


def rules_from_spec(spec: Any, env: Any, cls: type, **kwargs: Any):
    """A new ``cls`` (HFQL) model on ``env`` whose initial q makes the spec's actions greedy.

    :param spec: a dict, a .yml/.yaml/.json path or YAML text (see the module docstring)
    :param env: the environment (a Gymnasium env, a VecEnv or an id)
    :param cls: the algorithm class (``HFQL.from_rules`` passes itself)
    :param kwargs: further HFQL arguments (they win over the spec's ``hyperparameters``)
    """
    spec = load_rule_spec(spec)
    membership, grid = spec_layout(spec)
    params = dict(spec.get("hyperparameters") or {})
    if not isinstance(spec.get("hyperparameters") or {}, Mapping):
        raise ValueError("rule spec 'hyperparameters' must be a mapping of HFQL arguments")
    params.update(kwargs)
    for key, value in (("membership", membership), ("grid", grid)):
        if (
            key in params
            and value is not None
            and params[key] != value
            and tuple(np.atleast_1d(params[key])) != value
        ):
            raise ValueError(f"{key}={params[key]!r} conflicts with the rule spec's {key} {value!r}")
    params["membership"] = membership
    if grid is not None:
        params["grid"] = grid[0] if len(grid) == 1 else grid
    elif "grid" not in params:
        raise ValueError("rule spec needs a 'grid' (sets per input) or inputs that all list their labels")
    params.pop("variant", None)
    margin = spec.get("margin", 1.0)
    if (
        isinstance(margin, bool)
        or not isinstance(margin, (int, float))
        or not margin > 0
        or not math.isfinite(margin)
    ):
        raise ValueError(f"rule spec 'margin' must be a positive number, got {margin!r}")
    model = cls("FuzzyPolicy", env, **params)
    chosen = resolve_rule_spec(spec, model.policy)
    apply_root_actions(model, chosen, float(margin))
    model.policy.check_rule_base()
    return model


def apply_root_actions(model: Any, chosen: np.ndarray, margin: float = 1.0) -> None:
    """Make candidate ``chosen[i]`` greedy in root rule i (skip -1) of a fresh (unsplit) model."""
    policy = model.policy
    if policy.layout.tilings > 1:
        raise ValueError(
            f"rules are written one per combination of input sets of one grid, but this model has "
            f"tilings={policy.layout.tilings} shifted copies of it; build it with tilings=1"
        )
    n_roots = policy.layout.n_roots
    if policy.n_rules != n_roots or not np.all(policy.alive.numpy()[:n_roots] == 1):
        raise ValueError("rules can only be written into a fresh rule base (before any rule was split)")
    chosen = np.asarray(chosen, dtype=np.int64).reshape(-1)
    if chosen.shape[0] != n_roots:
        raise ValueError(f"expected {n_roots} root actions, got {chosen.shape[0]}")
    q = policy.q.numpy()
    base = float(policy.q_init)
    for i in np.flatnonzero(chosen >= 0):
        q[i, :] = base
        q[i, chosen[i]] = base + margin


__all__ = [
    "MAX_SPEC_BYTES",
    "apply_root_actions",
    "load_rule_spec",
    "resolve_rule_spec",
    "rules_from_spec",
    "spec_layout",
]
