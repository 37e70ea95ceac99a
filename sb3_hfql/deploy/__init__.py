"""Exports that other engines read: C99, ONNX, fuzzylite FLL and MATLAB FIS (see docs/guide/deploy.rst).

Every exporter starts from :func:`greedy_controller`, the greedy policy of a model as plain data.
"""

from __future__ import annotations

from sb3_hfql.deploy.c import c_sources, export_c
from sb3_hfql.deploy.controller import DeployError, GreedyController, greedy_controller
from sb3_hfql.deploy.fis import export_fis, fis_text
from sb3_hfql.deploy.fll import export_fll, fll_text
from sb3_hfql.deploy.onnx import export_onnx, onnx_bytes
from sb3_hfql.deploy.terms import FuzzySystem, fuzzy_system

__all__ = [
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
