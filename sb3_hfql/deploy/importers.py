"""An engineer's fuzzy controller (fuzzylite FLL or MATLAB FIS) as the starting rule base of HFQL.

``HFQL.from_fll(path, env, **kwargs)`` / ``HFQL.from_fis(path, env, **kwargs)`` read a zero-order
Takagi-Sugeno controller, map it onto a fresh rule base, and return a model whose greedy policy
is that controller; ``learn`` then fine-tunes it (and, with ``max_rules``, grows it).

What maps onto the rule base
----------------------------
- Inputs, in file order, one per observation input; their ranges become ``observation_bounds``.
- On each input, terms forming a uniform partition of its range: ``K >= 2`` triangles whose
  peaks are evenly spaced from the low to the high end of the range, each reaching its
  neighbours' peaks (the edge terms may extend past the range, or be shoulders), which is a
  triangular grid of ``K`` sets; or ``K >= 1`` rectangles tiling the range evenly (a crisp grid
  of ``K`` cells). The two kinds cannot be mixed.
- Rules ``if x0 is A and x1 is B then ...`` with the product conjunction (``AlgebraicProduct``,
  FIS ``AndMethod='prod'``) and weight 1, one for every combination of input terms. An input a
  rule leaves out (FIS index 0) matches each of its terms, which is the same controller because
  the terms sum to 1 everywhere.
- Outputs: for Box actions, one output per action dimension, whose constants become that
  dimension's candidate actions (``action_centres``) and which ``WeightedAverage`` (``wtaver``)
  defuzzifies, as our centre of sums does. For Discrete actions, either one output whose
  constants are action indices (each rule's action; the model then acts by the argmax of the
  blended q, as HFQL always does on Discrete actions) or one output per action (the ``q<j>``
  outputs :func:`~sb3_hfql.deploy.export_fll` writes), whose constants become the q rows.

Everything else (Gaussian or trapezoid terms, uneven partitions, hedges, ``or``, ``not``,
Mamdani systems, other conjunctions, other weights, missing rule combinations) is refused with
a :class:`~sb3_hfql.deploy.DeployError` that names it and says why. Files are read as
``from_export`` reads its own: regular files only, at most
:data:`~sb3_hfql.deploy.files.MAX_CONTROLLER_BYTES`, and the resulting rule base is validated by
:func:`~sb3_hfql.rulebase.validate.validate_rule_base` before the model is returned.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from gymnasium import spaces

from sb3_hfql.deploy.controller import DeployError
from sb3_hfql.deploy.files import read_capped_text

# A partition's points may be written with few decimals (0.07 / 3): equal within this share of the range.
GRID_TOLERANCE = 1e-6
MAX_TERMS_PER_INPUT = 4096


@dataclass
class ImportedVariable:
    name: str
    low: float
    high: float
    terms: dict[str, tuple[str, tuple[float, ...]]] = field(default_factory=dict)


@dataclass
class ImportedRule:
    antecedent: dict[str, str]  # input name -> term name (inputs left out match every term)
    consequent: dict[str, str]  # output name -> term name
    weight: float
    where: str


@dataclass
class ImportedSystem:
    """A parsed controller, in the formats' shared terms (see the module docstring)."""

    source: str
    inputs: list[ImportedVariable]
    outputs: list[ImportedVariable]
    rules: list[ImportedRule]


def _number(text: str, where: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise DeployError(f"{where}: {text!r} is not a number") from None
    return value


def _finite(value: float, where: str) -> float:
    if not math.isfinite(value):
        raise DeployError(f"{where}: {value} is not a finite number")
    return value


def _range(low: float, high: float, where: str) -> tuple[float, float]:
    _finite(low, where)
    _finite(high, where)
    if not low < high:
        raise DeployError(
            f"{where}: the range [{low}, {high}] is empty; the low end must be below the high end"
        )
    return low, high


# -- FLL ------------------------------------------------------------------------------------------
_FLL_TERMS = {"triangle": ("triangle", 3), "rectangle": ("rectangle", 2), "constant": ("constant", 1)}


def parse_fll(text: str, source: str) -> ImportedSystem:
    """The controller in FLL ``text`` (fuzzylite's language); ``source`` names it in errors."""
    inputs: list[ImportedVariable] = []
    outputs: list[ImportedVariable] = []
    rules: list[ImportedRule] = []
    section = None
    variable: ImportedVariable | None = None
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0].strip()
        where = f"{source} line {number}"
        if not line:
            continue
        key, sep, value = line.partition(":")
        key, value = key.strip(), value.strip()
        if not sep:
            raise DeployError(f"{where}: expected 'key: value', got {line!r}")
        if key in ("Engine", "RuleBlock"):
            section, variable = key, None
        elif key in ("InputVariable", "OutputVariable"):
            if not value.isidentifier():
                raise DeployError(f"{where}: variable name {value!r} must be an identifier")
            section = key
            variable = ImportedVariable(value, math.nan, math.nan)
            (inputs if key == "InputVariable" else outputs).append(variable)
        elif section is None:
            raise DeployError(f"{where}: {key!r} outside any Engine, variable or RuleBlock")
        elif key == "range" and variable is not None:
            parts = value.split()
            if len(parts) != 2:
                raise DeployError(f"{where}: range needs two numbers, got {value!r}")
            variable.low, variable.high = (_number(p, where) for p in parts)
        elif key == "term" and variable is not None:
            _fll_term(variable, value, where)
        elif key == "defuzzifier" and section == "OutputVariable":
            if (value.split() or [""])[0] != "WeightedAverage":
                raise DeployError(
                    f"{where}: defuzzifier {value!r}: only WeightedAverage (zero-order Takagi-Sugeno) matches "
                    f"HFQL's centre of sums; a Mamdani controller has no equivalent rule base"
                )
        elif key == "conjunction" and section == "RuleBlock":
            if value not in ("AlgebraicProduct", "none"):
                raise DeployError(
                    f"{where}: conjunction {value!r}: HFQL activates a rule with the product of its terms; "
                    f"use AlgebraicProduct (a different t-norm would change the controller)"
                )
        elif key == "rule" and section == "RuleBlock":
            rules.append(_fll_rule(value, where))
        elif key == "enabled" and value != "true":
            raise DeployError(f"{where}: a disabled {section} cannot be mapped; enable it or remove it")
    return ImportedSystem(source, inputs, outputs, rules)


def _fll_term(variable: ImportedVariable, value: str, where: str) -> None:
    parts = value.split()
    if len(parts) < 2:
        raise DeployError(f"{where}: a term needs a name and a kind, got {value!r}")
    name, kind = parts[0], parts[1].lower()
    if kind not in _FLL_TERMS:
        raise DeployError(
            f"{where}: term {name!r} is a {parts[1]}; only Triangle and Rectangle inputs (the rule base's "
            f"triangular and crisp sets) and Constant outputs have an equivalent"
        )
    kind, count = _FLL_TERMS[kind]
    numbers = tuple(_number(p, where) for p in parts[2:])
    if len(numbers) == count + 1:  # an optional height
        if numbers[-1] != 1.0:
            raise DeployError(
                f"{where}: term {name!r} has height {numbers[-1]}; only height 1 has an equivalent"
            )
        numbers = numbers[:-1]
    if len(numbers) != count:
        raise DeployError(f"{where}: a {parts[1]} takes {count} numbers, got {len(numbers)} in {value!r}")
    if name in variable.terms:
        raise DeployError(f"{where}: variable {variable.name!r} has two terms named {name!r}")
    variable.terms[name] = (kind, numbers)


_CLAUSE = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*) is ([A-Za-z_][A-Za-z0-9_]*)$")


def _clauses(text: str, where: str, what: str) -> dict[str, str]:
    found: dict[str, str] = {}
    for clause in text.split(" and "):
        match = _CLAUSE.match(clause.strip())
        if match is None:
            raise DeployError(
                f"{where}: cannot map the {what} {clause.strip()!r}: only 'variable is term' joined by 'and' "
                f"has an equivalent (no hedges, 'not', 'or' or parentheses)"
            )
        name, term = match.groups()
        if name in found:
            raise DeployError(f"{where}: the {what} names {name!r} twice")
        found[name] = term
    return found


def _fll_rule(text: str, where: str) -> ImportedRule:
    body = text.strip()
    weight = 1.0
    if " with " in body:
        body, _, weight_text = body.rpartition(" with ")
        weight = _number(weight_text.strip(), where)
    if not body.startswith("if ") or " then " not in body:
        raise DeployError(f"{where}: a rule reads 'if ... then ...', got {text!r}")
    condition, _, action = body[3:].partition(" then ")
    return ImportedRule(
        _clauses(condition, where, "condition"), _clauses(action, where, "consequent"), weight, where
    )


# -- FIS ------------------------------------------------------------------------------------------
_FIS_TERMS = {"trimf": 3, "trapmf": 4, "constant": 1}
_FIS_MF = re.compile(r"^'([^']*)'\s*:\s*'([^']*)'\s*,\s*\[([^\]]*)\]$")
_FIS_RULE = re.compile(r"^([-0-9.\s]+),([-0-9.\s]+)\(([^)]*)\)\s*:\s*([0-9]+)$")


def parse_fis(text: str, source: str) -> ImportedSystem:
    """The controller in MATLAB FIS ``text``; ``source`` names it in errors."""
    sections: dict[str, dict[str, str]] = {}
    rule_lines: list[tuple[str, str]] = []
    current = None
    for number, raw in enumerate(text.splitlines(), start=1):
        line = re.split("[%#]", raw, maxsplit=1)[0].strip()  # MATLAB comments with %, fuzzylite with #
        where = f"{source} line {number}"
        if not line:
            continue
        if line.startswith("[") and line.endswith("]"):
            current = line[1:-1]
            if current in sections:
                raise DeployError(f"{where}: section [{current}] appears twice")
            sections[current] = {}
            continue
        if current is None:
            raise DeployError(f"{where}: {line!r} before the first [section]")
        if current == "Rules":
            rule_lines.append((line, where))
            continue
        key, sep, value = line.partition("=")
        if not sep:
            raise DeployError(f"{where}: expected key=value in [{current}], got {line!r}")
        sections[current][key.strip()] = value.strip()
    system = sections.get("System")
    if system is None:
        raise DeployError(f"{source}: no [System] section; not a FIS file")
    expected = {"Type": "'sugeno'", "AndMethod": "'prod'", "DefuzzMethod": "'wtaver'"}
    for key, value in expected.items():
        if system.get(key, value) != value:
            raise DeployError(
                f"{source}: {key}={system.get(key)}: only {key}={value} (a zero-order Sugeno system with the "
                f"product t-norm and the weighted average) matches HFQL's rule base"
            )
    inputs = [
        _fis_variable(sections, f"Input{k}", source)
        for k in range(1, _count(system, "NumInputs", source) + 1)
    ]
    outputs = [
        _fis_variable(sections, f"Output{k}", source)
        for k in range(1, _count(system, "NumOutputs", source) + 1)
    ]
    rules = [_fis_rule(line, where, inputs, outputs) for line, where in rule_lines]
    return ImportedSystem(source, inputs, outputs, rules)


def _count(section: dict[str, str], key: str, source: str) -> int:
    value = section.get(key, "")
    if not value.isdigit() or not 0 < int(value) <= MAX_TERMS_PER_INPUT:
        raise DeployError(f"{source}: {key}={value!r} must be a whole number from 1 to {MAX_TERMS_PER_INPUT}")
    return int(value)


def _fis_variable(sections: dict[str, dict[str, str]], name: str, source: str) -> ImportedVariable:
    section = sections.get(name)
    where = f"{source} [{name}]"
    if section is None:
        raise DeployError(f"{source}: section [{name}] is missing")
    label = section.get("Name", "").strip("'")
    bounds = section.get("Range", "").strip("[]").split()
    if len(bounds) != 2:
        raise DeployError(f"{where}: Range={section.get('Range')!r} needs two numbers")
    variable = ImportedVariable(label or name, _number(bounds[0], where), _number(bounds[1], where))
    for m in range(1, _count(section, "NumMFs", where) + 1):
        text = section.get(f"MF{m}")
        match = _FIS_MF.match(text or "")
        if match is None:
            raise DeployError(f"{where}: MF{m}={text!r} is not 'name':'type',[parameters]")
        term, kind, numbers = match.groups()
        if kind not in _FIS_TERMS:
            raise DeployError(
                f"{where}: MF{m} {term!r} is a {kind}; only trimf, trapmf with vertical sides (a crisp cell) "
                f"and constant outputs have an equivalent"
            )
        values = tuple(_number(v, where) for v in numbers.replace(",", " ").split())
        if len(values) != _FIS_TERMS[kind]:
            raise DeployError(f"{where}: MF{m} ({kind}) takes {_FIS_TERMS[kind]} numbers, got {len(values)}")
        if kind == "trapmf":
            if not (values[0] == values[1] and values[2] == values[3]):
                raise DeployError(
                    f"{where}: MF{m} {term!r} is a trapezoid with sloped sides {list(values)}; only a rectangle "
                    f"(trapmf [s s e e], a crisp cell) has an equivalent"
                )
            variable.terms[f"MF{m}"] = ("rectangle", (values[0], values[2]))
        else:
            variable.terms[f"MF{m}"] = ("triangle" if kind == "trimf" else "constant", values)
    return variable


def _fis_rule(
    line: str, where: str, inputs: list[ImportedVariable], outputs: list[ImportedVariable]
) -> ImportedRule:
    match = _FIS_RULE.match(line)
    if match is None:
        raise DeployError(f"{where}: rule {line!r} is not 'inputs, outputs (weight) : connection'")
    left, right, weight_text, connection = match.groups()
    if connection != "1":
        raise DeployError(
            f"{where}: connection {connection} (OR) has no equivalent; HFQL's rules are AND rules"
        )

    def indices(text: str, variables: list[ImportedVariable], what: str) -> dict[str, str]:
        parts = text.split()
        if len(parts) != len(variables):
            raise DeployError(f"{where}: {len(parts)} {what} indices for {len(variables)} {what}s")
        chosen = {}
        for variable, part in zip(variables, parts, strict=True):
            value = float(part) if re.fullmatch(r"[0-9]+(\.0*)?", part) else -1.0  # 2 or 2.000 (fuzzylite)
            if value < 0:
                raise DeployError(
                    f"{where}: {what} index {part!r}: only 1.. (and 0, any) have an equivalent, no NOT"
                )
            index = int(value)
            if index > len(variable.terms):
                raise DeployError(
                    f"{where}: {variable.name} has {len(variable.terms)} MFs, the rule names MF{index}"
                )
            if index:
                chosen[variable.name] = f"MF{index}"
        return chosen

    return ImportedRule(
        indices(left, inputs, "input"), indices(right, outputs, "output"), _number(weight_text, where), where
    )


# -- onto the rule base ---------------------------------------------------------------------------
def _partition(variable: ImportedVariable, source: str) -> tuple[str, list[str]]:
    """The kind ("triangular"/"crisp") of an input's partition and its term names in grid order."""
    where = f"{source}: input {variable.name!r}"
    low, high = _range(variable.low, variable.high, where)
    kinds = {kind for kind, _ in variable.terms.values()}
    if not variable.terms:
        raise DeployError(f"{where} has no terms")
    if len(variable.terms) > MAX_TERMS_PER_INPUT:
        raise DeployError(f"{where} has {len(variable.terms)} terms, more than {MAX_TERMS_PER_INPUT}")
    if kinds - {"triangle", "rectangle"} or len(kinds) > 1:
        raise DeployError(f"{where} mixes term kinds {sorted(kinds)}; use all triangles or all rectangles")
    tolerance = GRID_TOLERANCE * (high - low)
    names = sorted(variable.terms, key=lambda n: variable.terms[n][1][-1 if kinds == {"rectangle"} else 1])
    k = len(names)
    if kinds == {"rectangle"}:
        step = (high - low) / k
        for m, name in enumerate(names):
            start, end = variable.terms[name][1]
            if abs(start - (low + m * step)) > tolerance or abs(end - (low + (m + 1) * step)) > tolerance:
                raise DeployError(
                    f"{where}: rectangle {name!r} [{start}, {end}] is not cell {m} of {k} equal cells of "
                    f"[{low}, {high}]; from_fll/from_fis map uniform partitions only"
                )
        return "crisp", names
    if k < 2:
        raise DeployError(f"{where} has one triangle; a triangular partition needs at least 2")
    step = (high - low) / (k - 1)
    for m, name in enumerate(names):
        a, b, c = variable.terms[name][1]
        peak = low + m * step
        left_ok = m == 0 or abs(a - (peak - step)) <= tolerance
        right_ok = m == k - 1 or abs(c - (peak + step)) <= tolerance
        if abs(b - peak) > tolerance or not (left_ok and right_ok) or not (a <= b <= c):
            raise DeployError(
                f"{where}: triangle {name!r} ({a}, {b}, {c}) is not set {m} of a uniform partition of "
                f"[{low}, {high}] into {k} triangles (peak {peak}, reaching {peak - step} and {peak + step}); "
                f"from_fll/from_fis map uniform partitions only (a grown or tiled rule base's export does not map: "
                f"use HFQL.export and HFQL.from_export for it)"
            )
    return "triangular", names


def _candidates(system: ImportedSystem, action_space: spaces.Space) -> tuple[Any, str]:
    """action_centres for HFQL and the consequent mode: "box", "index" or "q"."""
    source = system.source
    if isinstance(action_space, spaces.Box):
        width = int(np.prod(action_space.shape))
        if len(system.outputs) != width:
            raise DeployError(
                f"{source} has {len(system.outputs)} outputs for an action space of {width} dimensions; give one "
                f"output per action dimension"
            )
        centres = []
        low = np.asarray(action_space.low, dtype=np.float64).reshape(-1)
        high = np.asarray(action_space.high, dtype=np.float64).reshape(-1)
        for k, output in enumerate(system.outputs):
            values = sorted({_constant(output, name, source) for name in output.terms})
            if values[0] < low[k] or values[-1] > high[k]:
                raise DeployError(
                    f"{source}: output {output.name!r} has constants {values}, outside the action bounds "
                    f"[{low[k]}, {high[k]}]; every candidate action must be a valid action"
                )
            centres.append(values if len(values) > 1 else [values[0], values[0]])
        return centres, "box"
    if isinstance(action_space, spaces.Discrete):
        n = int(action_space.n)
        if len(system.outputs) == n:
            return None, "q"
        if len(system.outputs) == 1:
            output = system.outputs[0]
            for name in output.terms:
                value = _constant(output, name, source)
                if value != int(value) or not 0 <= value < n:
                    raise DeployError(
                        f"{source}: output {output.name!r} term {name!r} = {value} is not an action index 0..{n - 1}; "
                        f"a Discrete controller's constants name its actions"
                    )
            return None, "index"
        raise DeployError(
            f"{source} has {len(system.outputs)} outputs; a Discrete action space of {n} actions takes one output "
            f"of action indices or one q output per action"
        )
    raise DeployError(f"the action space {action_space} is neither Box nor Discrete")


def _constant(output: ImportedVariable, name: str, source: str) -> float:
    kind, values = output.terms[name]
    if kind != "constant":
        raise DeployError(
            f"{source}: output {output.name!r} term {name!r} is a {kind}; a zero-order Takagi-Sugeno output holds "
            f"Constant terms (a Mamdani controller has no equivalent)"
        )
    return _finite(values[0], f"{source}: output {output.name!r} term {name!r}")


def model_from_system(system: ImportedSystem, env: Any, cls: type, margin: float = 1.0, **kwargs: Any):
    """A new ``cls`` model on ``env`` whose greedy policy is the controller ``system``."""
    from sb3_hfql.rules.spec import apply_root_actions

    source = system.source
    if not system.inputs or not system.outputs or not system.rules:
        raise DeployError(f"{source} needs input variables, output variables and rules; it lacks some")
    for output in system.outputs:
        if not output.terms:
            raise DeployError(f"{source}: output {output.name!r} has no terms; give it Constant terms")
    names = [v.name for v in system.inputs + system.outputs]
    if len(set(names)) != len(names):
        raise DeployError(f"{source}: variable names {names} repeat; each variable needs its own name")
    partitions = [_partition(variable, source) for variable in system.inputs]
    memberships = {kind for kind, _ in partitions}
    if len(memberships) > 1:
        raise DeployError(
            f"{source} mixes triangle and rectangle inputs; the rule base is all fuzzy or all crisp"
        )
    grid = tuple(len(names) for _, names in partitions)
    bounds = ([v.low for v in system.inputs], [v.high for v in system.inputs])
    settings = {"membership": memberships.pop(), "grid": grid, "observation_bounds": bounds}
    for key, value in settings.items():
        if key in kwargs:
            raise DeployError(
                f"{key} comes from {source} ({value!r}); do not pass {key}={kwargs[key]!r} as well"
            )
    model_kwargs = dict(kwargs)
    model_kwargs.update(settings)
    probe = cls("FuzzyPolicy", env, _init_setup_model=False, **model_kwargs)
    n_inputs = int(np.prod(probe.observation_space.shape))
    if n_inputs != len(system.inputs):
        raise DeployError(
            f"{source} has {len(system.inputs)} inputs for an observation of {n_inputs}; give one input variable per "
            f"observation input, in the observation's order"
        )
    centres, mode = _candidates(system, probe.action_space)
    if centres is not None:
        if "action_centres" in kwargs:
            raise DeployError(
                f"action_centres come from {source}'s output constants; do not pass them as well"
            )
        model_kwargs["action_centres"] = tuple(tuple(c) for c in centres)
    model = cls("FuzzyPolicy", env, **model_kwargs)
    chosen, q_rows = _root_consequents(system, partitions, model, mode, centres)
    if mode == "q":
        policy_q = model.policy.q.numpy()
        policy_q[: len(q_rows)] = q_rows
    else:
        apply_root_actions(model, chosen, float(margin))
    model.policy.check_rule_base()
    return model


def _root_consequents(system, partitions, model, mode, centres):
    """Per root rule (C order) the chosen candidate, or (mode "q") the q row; refuses gaps and clashes."""
    source = system.source
    names = [v.name for v in system.inputs]
    positions = [{term: m for m, term in enumerate(order)} for _, order in partitions]
    shape = tuple(len(order) for _, order in partitions)
    n_roots = int(np.prod(shape))
    n_actions = model.policy.n_actions
    chosen = np.full(n_roots, -1, dtype=np.int64)
    q_rows = np.full((n_roots, n_actions), np.nan)
    for rule in system.rules:
        if rule.weight != 1.0:
            raise DeployError(
                f"{rule.where}: weight {rule.weight}: the initial grid's rules have weight 1 (grown rules carry "
                f"other weights, but only a uniform grid maps); remove the weight"
            )
        for name in rule.antecedent:
            if name not in names:
                raise DeployError(f"{rule.where}: no input variable {name!r} (inputs: {names})")
        axes = []
        for k, name in enumerate(names):
            term = rule.antecedent.get(name)
            if term is None:
                axes.append(range(shape[k]))
            elif term not in positions[k]:
                raise DeployError(f"{rule.where}: input {name!r} has no term {term!r}")
            else:
                axes.append(range(positions[k][term], positions[k][term] + 1))
        target, row = _consequent(system, rule, mode, centres, n_actions)
        for index in np.ndindex(*(len(a) for a in axes)):
            root = int(np.ravel_multi_index(tuple(a[i] for a, i in zip(axes, index, strict=True)), shape))
            if mode == "q":
                if not np.isnan(q_rows[root]).all() and not np.array_equal(q_rows[root], row):
                    raise DeployError(f"{rule.where}: a second rule for the same combination of input terms")
                q_rows[root] = row
            else:
                if chosen[root] not in (-1, target):
                    raise DeployError(
                        f"{rule.where}: a second rule with another action for the same combination of input terms"
                    )
                chosen[root] = target
    missing = np.flatnonzero(chosen < 0) if mode != "q" else np.flatnonzero(np.isnan(q_rows).any(axis=1))
    if len(missing):
        example = np.unravel_index(int(missing[0]), shape)
        words = " and ".join(f"{names[k]} is {partitions[k][1][example[k]]}" for k in range(len(names)))
        raise DeployError(
            f"{source}: {len(missing)} of the {n_roots} combinations of input terms have no rule (e.g. {words}); "
            f"HFQL's grid has a rule for each, so add them"
        )
    return chosen, q_rows


def _consequent(system, rule, mode, centres, n_actions):
    """(candidate index, q row) of a rule's consequent."""
    for name in rule.consequent:
        if name not in [v.name for v in system.outputs]:
            raise DeployError(f"{rule.where}: no output variable {name!r}")
    missing = [v.name for v in system.outputs if v.name not in rule.consequent]
    if missing:
        raise DeployError(f"{rule.where}: the rule gives no value for output(s) {missing}")
    values = []
    for output in system.outputs:
        term = rule.consequent[output.name]
        if term not in output.terms:
            raise DeployError(f"{rule.where}: output {output.name!r} has no term {term!r}")
        values.append(_constant(output, term, system.source))
    if mode == "q":
        return -1, np.array(values)
    if mode == "index":
        return int(values[0]), None
    index = 0
    for k, value in enumerate(values):  # the candidates are the product grid, first dimension outermost
        axis = centres[k]
        index = index * len(axis) + axis.index(value)
    return index, None


def from_fll(cls: type, path: str | os.PathLike, env: Any, **kwargs: Any):
    """``cls`` (HFQL) model whose greedy policy is the FLL controller at ``path`` (see the module docstring).

    :param kwargs: HFQL arguments (not ``membership``, ``grid``, ``observation_bounds`` or, for Box
        actions, ``action_centres``: the file gives them), and ``margin`` (default 1): how far a
        rule's action starts above ``q_init`` in its q row
    """
    text = read_capped_text(path, "FLL file")
    return model_from_system(parse_fll(text, str(path)), env, cls, **kwargs)


def from_fis(cls: type, path: str | os.PathLike, env: Any, **kwargs: Any):
    """``cls`` (HFQL) model whose greedy policy is the FIS controller at ``path`` (see the module
    docstring); ``kwargs`` as for :func:`from_fll`."""
    text = read_capped_text(path, "FIS file")
    return model_from_system(parse_fis(text, str(path)), env, cls, **kwargs)
