"""The greedy controller as ONNX: a small torch module exported with ``torch.onnx.export``.

The graph takes ``observation``, a (batch, d) float64 tensor, and returns ``action``: (batch,
action_dim) float64 for Box actions, (batch,) int64 candidate indices for Discrete ones. It
computes every rule's activation densely (the rules are few) with the kernels' formulas, so it
agrees with ``predict(obs, deterministic=True)`` to the rounding of the sums, whose order
onnxruntime chooses (measured: under 1e-15 relative); Discrete ties go to the first candidate
as in the kernels. Run it with ``onnxruntime.InferenceSession(path).run(None, {"observation": x})``.
"""

from __future__ import annotations

import io
import os
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch as th

from sb3_hfql.deploy.controller import DeployError, GreedyController, greedy_controller
from sb3_hfql.deploy.files import write_bytes

OPSET = 17


class GreedyControllerModule(th.nn.Module):
    """The greedy policy of a :class:`GreedyController` as torch operations (float64 throughout)."""

    # The registered buffers (declared for type checkers).
    obs_low: th.Tensor
    scale: th.Tensor
    top: th.Tensor
    centre: th.Tensor
    half_width: th.Tensor
    lower: th.Tensor
    upper: th.Tensor
    weight: th.Tensor
    rows: th.Tensor
    out_low: th.Tensor
    out_high: th.Tensor

    def __init__(self, controller: GreedyController):
        super().__init__()
        arrays = controller.arrays()
        low, high = controller.obs_low, controller.obs_high
        self.crisp = controller.membership == "crisp"
        self.discrete = controller.discrete
        self.n_inputs = controller.n_inputs

        def buffer(name: str, value: Any) -> None:
            self.register_buffer(name, th.as_tensor(np.asarray(value, dtype=np.float64)))

        buffer("obs_low", low)
        buffer("scale", controller.lattice_high / (high - low))  # as the kernels compute it
        buffer("top", controller.lattice_high - (0.5 if self.crisp else 0.0))
        buffer("centre", arrays["centre"])
        buffer("half_width", arrays["half_width"])
        buffer("lower", arrays["centre"] - arrays["half_width"])
        buffer("upper", arrays["centre"] + arrays["half_width"])
        buffer("weight", arrays["weight"])
        buffer("rows", arrays["q"] if self.discrete else arrays["consequent"])
        buffer("out_low", np.maximum(controller.candidate_low, controller.action_low))
        buffer("out_high", np.minimum(controller.candidate_high, controller.action_high))

    def forward(self, observation: th.Tensor) -> th.Tensor:
        t = (observation - self.obs_low) * self.scale
        t = th.minimum(th.maximum(t, th.zeros_like(t)), self.top)
        point = t.unsqueeze(1)  # (batch, 1, d) against (rules, d)
        if self.crisp:
            factor = ((point >= self.lower) & (point < self.upper)).to(th.float64)
        else:
            gap = th.abs(point - self.centre)
            factor = th.where(gap < self.half_width, 1.0 - gap / self.half_width, th.zeros_like(gap))
        mu = self.weight * factor[:, :, 0]
        for k in range(1, self.n_inputs):  # the kernels' order of the product
            mu = mu * factor[:, :, k]
        total = mu.sum(dim=1, keepdim=True)
        covered = total > 0.0
        normalised = mu * (1.0 / th.where(covered, total, th.ones_like(total)))
        blend = th.where(covered, normalised @ self.rows, th.zeros((1, 1), dtype=th.float64))
        if self.discrete:
            return th.argmax(blend, dim=1)
        return th.minimum(th.maximum(blend, self.out_low), self.out_high)


def onnx_bytes(controller: GreedyController) -> bytes:
    """The ONNX model of a controller, serialised."""
    module = GreedyControllerModule(controller).eval()
    example = th.as_tensor(np.stack([controller.obs_low, controller.obs_high]))
    buffer = io.BytesIO()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the TorchScript exporter announces its deprecation
        th.onnx.export(
            module,
            (example,),
            buffer,  # type: ignore[arg-type]  # torch writes to file objects too
            input_names=["observation"],
            output_names=["action"],
            dynamic_axes={"observation": {0: "batch"}, "action": {0: "batch"}},
            opset_version=OPSET,
            dynamo=False,
        )
    return buffer.getvalue()


def export_onnx(
    model: Any, path: str | os.PathLike, input_names: Any = None, action_names: Any = None
) -> Path:
    """Write the greedy controller of ``model`` to ``path`` (``.onnx``) atomically; returns it.

    Needs the ``onnx`` package for torch's exporter (``pip install sb3-hfql[deploy]``). The graph's
    one input is the whole observation, so ``input_names`` / ``action_names`` are only checked.
    """
    target = Path(path)
    if target.suffix != ".onnx":
        raise DeployError(f"export_onnx writes a .onnx file; got {target}, give a path ending in .onnx")
    try:
        import onnx  # noqa: F401  # torch's exporter needs it
    except ImportError:
        raise DeployError(
            "exporting to ONNX needs the onnx package: pip install 'sb3-hfql[deploy]' (or pip install onnx)"
        ) from None
    controller = greedy_controller(model, input_names, action_names)
    write_bytes({target: onnx_bytes(controller)})
    return target
