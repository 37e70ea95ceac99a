"""The greedy controller as a MATLAB Fuzzy Logic Toolbox FIS file (``readfis``; fuzzylite reads it).

``export_fis(model, "controller.fis")`` writes a ``sugeno`` system with ``AndMethod='prod'``
and ``DefuzzMethod='wtaver'``: triangles as ``trimf``, crisp cells as ``trapmf [s s e e]``
(MATLAB has no rectangle), constant outputs, and each rule's weight in parentheses. What it
holds, and how Discrete actions are carried, is in :mod:`sb3_hfql.deploy.terms`.

FIS has no equivalent of FLL's ``lock-range``: the kernels clip an input outside its range onto
the range, while FIS engines differ (fuzzylite's FIS importer leaves the ranges unlocked), so
clip inputs into ``Range`` before evaluating the file, and expect the output ranges not to clip
the weighted average (it stays within the constants' range up to rounding anyway).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from sb3_hfql.deploy.terms import FuzzySystem, SystemVariable, export_text, number

_FIS_KIND = {"triangle": "trimf", "rectangle": "trapmf", "constant": "constant"}


def _parameters(kind: str, parameters: tuple[float, ...]) -> str:
    if kind == "rectangle":
        start, end = parameters
        parameters = (start, start, end, end)
    return "[" + " ".join(number(p) for p in parameters) + "]"


def _variable(section: str, variable: SystemVariable) -> list[str]:
    lines = [
        f"[{section}]",
        f"Name='{variable.name}'",
        f"Range=[{number(variable.low)} {number(variable.high)}]",
        f"NumMFs={len(variable.terms)}",
    ]
    for n, term in enumerate(variable.terms, start=1):
        lines.append(
            f"MF{n}='{term.name}':'{_FIS_KIND[term.kind]}',{_parameters(term.kind, term.parameters)}"
        )
    return lines + [""]


def fis_text(system: FuzzySystem) -> str:
    """The FIS text of a fuzzy system."""
    lines = [
        "[System]",
        f"Name='{system.name}'",
        "Type='sugeno'",
        "Version=2.0",
        f"NumInputs={len(system.inputs)}",
        f"NumOutputs={len(system.outputs)}",
        f"NumRules={len(system.rules)}",
        "AndMethod='prod'",
        "OrMethod='probor'",
        "ImpMethod='prod'",
        "AggMethod='sum'",
        "DefuzzMethod='wtaver'",
        "",
    ]
    for k, variable in enumerate(system.inputs, start=1):
        lines += _variable(f"Input{k}", variable)
    for k, variable in enumerate(system.outputs, start=1):
        lines += _variable(f"Output{k}", variable)
    lines.append("[Rules]")
    for rule in system.rules:
        antecedent = " ".join(str(n + 1) for n in rule.antecedent)
        consequent = " ".join(str(n + 1) for n in rule.consequent)
        lines.append(f"{antecedent}, {consequent} ({number(rule.weight)}) : 1")
    return "\n".join(lines) + "\n"


def export_fis(
    model: Any,
    path: str | os.PathLike,
    name: str | None = None,
    input_names: Any = None,
    action_names: Any = None,
) -> Path:
    """Write the greedy controller of ``model`` to ``path`` (``.fis``) atomically; returns it.

    The arguments are those of :func:`~sb3_hfql.deploy.fll.export_fll`.
    """
    return export_text(model, path, ".fis", fis_text, name, input_names, action_names)
