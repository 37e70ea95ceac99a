"""Exports that other engines read: C99, ONNX, fuzzylite FLL and MATLAB FIS (see docs/guide/deploy.rst).

Every exporter starts from :func:`greedy_controller`, the greedy policy of a model as plain data.
"""

from __future__ import annotations

from sb3_hfql.deploy.c import c_sources, export_c
from sb3_hfql.deploy.controller import DeployError, GreedyController, greedy_controller
from sb3_hfql.deploy.onnx import export_onnx, onnx_bytes

__all__ = [
    "DeployError",
    "GreedyController",
    "c_sources",
    "export_c",
    "export_onnx",
    "greedy_controller",
    "onnx_bytes",
]
