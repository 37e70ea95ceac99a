"""Exports that other engines read: C99, ONNX, fuzzylite FLL and MATLAB FIS (see docs/guide/deploy.rst).

Every exporter starts from :func:`greedy_controller`, the greedy policy of a model as plain data.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from sb3_hfql.deploy.c import c_sources, export_c
from sb3_hfql.deploy.controller import DeployError, GreedyController, greedy_controller
from sb3_hfql.deploy.fis import export_fis, fis_text
from sb3_hfql.deploy.fll import export_fll, fll_text
from sb3_hfql.deploy.onnx import export_onnx, onnx_bytes
from sb3_hfql.deploy.terms import FuzzySystem, fuzzy_system

# The formats by the suffix of the file written (the CLI's `sb3-hfql export MODEL OUT` picks by it).
EXPORTERS: dict[str, Callable[..., Any]] = {
    ".c": export_c,
    ".onnx": export_onnx,
    ".fll": export_fll,
    ".fis": export_fis,
}
# Suffixes of formats this package does not write, with what to do instead.
REFUSED_SUFFIXES = {
    ".h": "give the .c path: export_c writes the .h header beside it",
    ".fcl": "write a .fll and convert it with the fuzzylite tool: fuzzylite -i OUT.fll -of fcl -o OUT.fcl",
    ".zip": "a .zip is an SB3 save (HFQL.save, `sb3-hfql train`), not an export",
    ".cpp": "write a .c file: it compiles as C++ too",
}


def deploy_format(path: str | os.PathLike) -> str | None:
    """The deploy format a path's suffix asks for (``".c"``, ``".onnx"``, ``".fll"``, ``".fis"``), or None
    (an sb3-hfql JSON + NPZ export); a DeployError for a suffix naming a format not written here."""
    suffix = Path(path).suffix.lower()
    if suffix in REFUSED_SUFFIXES:
        raise DeployError(
            f"cannot export to {Path(path).name}: {suffix} is not a format sb3-hfql writes; "
            f"{REFUSED_SUFFIXES[suffix]} (formats: {', '.join(EXPORTERS)}, or JSON + NPZ for any other name)"
        )
    if suffix in EXPORTERS and Path(path).suffix != suffix:
        raise DeployError(f"write the suffix in lower case: {Path(path).with_suffix(suffix).name}")
    return suffix if suffix in EXPORTERS else None


def export_deployed(model: Any, path: str | os.PathLike, **names: Any) -> list[Path]:
    """Export ``model`` in the format of ``path``'s suffix (see :data:`EXPORTERS`); returns the files
    written. ``names``: ``input_names``/``action_names`` for the exporter."""
    suffix = deploy_format(path)
    if suffix is None:
        raise DeployError(
            f"{path} has no deploy suffix ({', '.join(EXPORTERS)}); use HFQL.export for JSON + NPZ"
        )
    written = EXPORTERS[suffix](model, path, **names)
    return list(written) if isinstance(written, tuple) else [written]


__all__ = [
    "EXPORTERS",
    "REFUSED_SUFFIXES",
    "deploy_format",
    "export_deployed",
    "DeployError",
    "FuzzySystem",
    "GreedyController",
    "c_sources",
    "export_c",
    "export_fis",
    "export_fll",
    "export_onnx",
    "fis_text",
    "fll_text",
    "fuzzy_system",
    "greedy_controller",
    "onnx_bytes",
]
