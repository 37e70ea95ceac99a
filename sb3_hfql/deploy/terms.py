"""What the fuzzy-logic formats (FLL, FIS) share: a controller as named terms and zero-order rules.

A :class:`FuzzySystem` is a :class:`~sb3_hfql.deploy.controller.GreedyController` written the
way fuzzy engines hold it: per input the distinct sets its rules use (triangles, or rectangles
for crisp cells), per output a list of constants, and rules "IF x0 is s1 AND x1 is s4 THEN a0 is
c2 WITH weight" (a zero-order Takagi-Sugeno system: product t-norm, weighted-average
defuzzifier, the rule weight multiplying the activation, which is our centre of sums).

Outputs
-------
- Box actions: one output per action dimension, whose constants are the candidate values on
  that dimension; each rule's consequent is its greedy candidate. The output's range is the
  candidates' range (inside the action bounds) with ``lock-range``, as the kernels clip the
  blend; its default (the value when no rule fires) is 0 clipped into that range, as the kernels
  act on an empty match set.
- Discrete actions: a weighted average of the candidates' indices is not the kernels' argmax,
  and neither format has an argmax. The export therefore carries one output per candidate
  action, ``q<j>``, whose value is the blended q of that candidate (each rule's consequent on
  ``q<j>`` is its own ``q[i, j]``, a constant of its own); the action is the index of the
  largest output, the first on ties, which the host program computes. Default 0 (an empty
  match set blends nothing: every output 0, action 0, as in the kernels).

Crisp cells are half-open ``[start, end)`` in the kernels and closed rectangles in the engines:
each rectangle's end is moved one floating-point step down (except at the top bound), so a
point on a boundary between two cells activates one of them, as in the kernels.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sb3_hfql.deploy.controller import DeployError, GreedyController, greedy_controller
from sb3_hfql.deploy.files import write_texts


@dataclass(frozen=True)
class NamedTerm:
    """A named membership function or constant: ``kind`` is triangle, rectangle or constant."""

    name: str
    kind: str
    parameters: tuple[float, ...]


@dataclass(frozen=True)
class SystemVariable:
    name: str
    low: float
    high: float
    terms: tuple[NamedTerm, ...]
    default: float = math.nan
    lock_range: bool = True


@dataclass(frozen=True)
class SystemRule:
    """Term indices per input and per output (into the variables' terms), and the weight."""

    antecedent: tuple[int, ...]
    consequent: tuple[int, ...]
    weight: float


@dataclass(frozen=True)
class FuzzySystem:
    name: str
    description: str
    inputs: tuple[SystemVariable, ...]
    outputs: tuple[SystemVariable, ...]
    rules: tuple[SystemRule, ...]
    discrete: bool


def number(value: float) -> str:
    """A float as its shortest round-trip decimal (a finite number is required)."""
    value = float(value)
    if not math.isfinite(value):
        raise DeployError(
            f"the controller holds the non-finite number {value}; fuzzy files hold finite numbers"
        )
    return repr(value)


# Words of fuzzylite's rule language (and its hedges): a variable with such a name breaks the rules.
RESERVED_NAMES = frozenset(
    {"if", "then", "and", "or", "is", "with", "not", "any", "very", "somewhat", "seldom", "extremely", "none"}
)


def fuzzy_system(controller: GreedyController, name: str = "hfql_controller") -> FuzzySystem:
    """The controller as named input sets, output constants and rules (see the module docstring)."""
    if not (name.isidentifier() and name.isascii()):
        raise DeployError(f"engine name {name!r} must be an identifier (letters, digits, _)")
    for label in (*(v.name for v in controller.inputs), *controller.action_names):
        if label.lower() in RESERVED_NAMES:
            raise DeployError(
                f"variable name {label!r} is a word of fuzzylite's rule language; choose another name"
            )
    crisp = controller.membership == "crisp"
    inputs = []
    antecedents: list[list[int]] = [[] for _ in controller.rules]
    for k, variable in enumerate(controller.inputs):
        keys: dict[tuple[float, ...], int] = {}
        for r, rule in enumerate(controller.rules):
            term = rule.terms[k]
            if crisp:
                end = term.end if term.end >= variable.high else float(np.nextafter(term.end, -np.inf))
                key: tuple[float, ...] = (term.start, end)
            else:
                key = (term.start, term.peak, term.end)
            antecedents[r].append(keys.setdefault(key, len(keys)))
        ordered = sorted(keys, key=lambda key: (key[0], key[-1]))
        renumber = {keys[key]: n for n, key in enumerate(ordered)}
        for row in antecedents:
            row[k] = renumber[row[k]]
        terms = tuple(
            NamedTerm(f"s{n}", "rectangle" if crisp else "triangle", key) for n, key in enumerate(ordered)
        )
        inputs.append(SystemVariable(variable.name, variable.low, variable.high, terms))

    outputs = []
    consequents: list[list[int]] = [[] for _ in controller.rules]
    if controller.discrete:
        arrays = controller.arrays()
        q = arrays["q"]
        for j, output in enumerate(controller.action_names):
            terms = tuple(
                NamedTerm(f"r{rule.node}", "constant", (float(q[r, j]),))
                for r, rule in enumerate(controller.rules)
            )
            for r in range(len(controller.rules)):
                consequents[r].append(r)
            low, high = float(q[:, j].min()), float(q[:, j].max())
            outputs.append(SystemVariable(output, low, max(high, low), terms, default=0.0, lock_range=False))
        description = (
            f"{len(controller.rules)} {controller.membership} rules exported by sb3-hfql. Discrete actions: "
            f"output q<j> is candidate j's blended q; the action is the index of the largest output "
            f"(the first on ties)"
        )
    else:
        low = np.maximum(controller.candidate_low, controller.action_low)
        high = np.minimum(controller.candidate_high, controller.action_high)
        for k, output in enumerate(controller.action_names):
            values = sorted({float(v) for v in controller.candidates[:, k]})
            index = {v: n for n, v in enumerate(values)}
            terms = tuple(NamedTerm(f"c{n}", "constant", (v,)) for n, v in enumerate(values))
            for r, rule in enumerate(controller.rules):
                consequents[r].append(index[float(controller.candidates[rule.greedy, k])])
            default = float(min(max(0.0, low[k]), high[k]))
            outputs.append(SystemVariable(output, float(low[k]), float(high[k]), terms, default=default))
        description = (
            f"{len(controller.rules)} {controller.membership} rules exported by sb3-hfql: zero-order "
            f"Takagi-Sugeno, product t-norm, weighted average (the centre of sums)"
        )
    rules = tuple(
        SystemRule(tuple(antecedents[r]), tuple(consequents[r]), rule.weight)
        for r, rule in enumerate(controller.rules)
    )
    for system_rule in rules:
        if not (0.0 < system_rule.weight <= 1.0):
            raise DeployError(
                f"a rule weight of {system_rule.weight} is outside (0, 1], which fuzzylite and MATLAB "
                f"accept; this rule base was not grown by sb3-hfql (rescale its weights)"
            )
    return FuzzySystem(name, description, tuple(inputs), tuple(outputs), rules, controller.discrete)


def export_text(
    model: Any,
    path: str | os.PathLike,
    suffix: str,
    render: Callable[[FuzzySystem], str],
    name: str | None,
    input_names: Any,
    action_names: Any,
) -> Path:
    """Write ``render(fuzzy_system(...))`` of ``model``'s greedy controller to ``path`` atomically."""
    target = Path(path)
    if target.suffix != suffix:
        raise DeployError(
            f"export_{suffix[1:]} writes a {suffix} file; got {target}, give a path ending in {suffix}"
        )
    if name is None:
        stem = target.stem.replace("-", "_").replace(".", "_")
        name = stem if stem.isidentifier() and stem.isascii() else "hfql_controller"
    controller = greedy_controller(model, input_names, action_names)
    write_texts({target: render(fuzzy_system(controller, name))})
    return target
