"""The greedy controller as a fuzzylite FLL file (fuzzylite 6 and 7, pyfuzzylite 8).

``export_fll(model, "controller.fll")`` writes a zero-order Takagi-Sugeno engine (see
:mod:`sb3_hfql.deploy.terms` for what it holds and for Discrete actions). Load it with
pyfuzzylite::

    import fuzzylite as fl
    engine = fl.FllImporter().from_file("controller.fll")
    engine.input_variable("x0").value = -0.5
    engine.input_variable("x1").value = 0.01
    engine.process()
    engine.output_variable("a0").value

or with the C++ engine (``fuzzylite -i controller.fll -of fld -d inputs.fld -o outputs.fld``).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from sb3_hfql.deploy.terms import FuzzySystem, SystemVariable, export_text, number

_FLL_KIND = {"triangle": "Triangle", "rectangle": "Rectangle", "constant": "Constant"}


def _variable(kind: str, variable: SystemVariable, extra: list[str]) -> list[str]:
    lines = [
        f"{kind}: {variable.name}",
        "  enabled: true",
        f"  range: {number(variable.low)} {number(variable.high)}",
        f"  lock-range: {'true' if variable.lock_range else 'false'}",
        *extra,
    ]
    for term in variable.terms:
        lines.append(
            f"  term: {term.name} {_FLL_KIND[term.kind]} {' '.join(number(p) for p in term.parameters)}"
        )
    return lines


def fll_text(system: FuzzySystem) -> str:
    """The FLL text of a fuzzy system."""
    lines = [f"Engine: {system.name}", f"  description: {system.description}"]
    for variable in system.inputs:
        lines += _variable("InputVariable", variable, [])
    for variable in system.outputs:
        lines += _variable(
            "OutputVariable",
            variable,
            [
                "  aggregation: none",
                "  defuzzifier: WeightedAverage TakagiSugeno",
                f"  default: {number(variable.default)}",
                "  lock-previous: false",
            ],
        )
    lines += [
        "RuleBlock: rules",
        "  enabled: true",
        "  conjunction: AlgebraicProduct",
        "  disjunction: none",
        "  implication: none",
        "  activation: General",
    ]
    for rule in system.rules:
        condition = " and ".join(
            f"{variable.name} is {variable.terms[n].name}"
            for variable, n in zip(system.inputs, rule.antecedent, strict=True)
        )
        action = " and ".join(
            f"{variable.name} is {variable.terms[n].name}"
            for variable, n in zip(system.outputs, rule.consequent, strict=True)
        )
        weight = "" if rule.weight == 1.0 else f" with {number(rule.weight)}"
        lines.append(f"  rule: if {condition} then {action}{weight}")
    return "\n".join(lines) + "\n"


def export_fll(
    model: Any,
    path: str | os.PathLike,
    name: str | None = None,
    input_names: Any = None,
    action_names: Any = None,
) -> Path:
    """Write the greedy controller of ``model`` to ``path`` (``.fll``) atomically; returns it.

    :param name: the engine's name (default: the file's stem, or ``hfql_controller``)
    :param input_names: one name per input (default ``x0, x1, ...``)
    :param action_names: Box: one per action dimension (default ``a0, ...``); Discrete: one per
        candidate (default ``q0, ...``)
    """
    return export_text(model, path, ".fll", fll_text, name, input_names, action_names)
