"""Crafted files for the hardening tests: exports and SB3 zips edited and re-signed, so that only
the structural checks (not the checksums) stand between them and the kernels."""

from __future__ import annotations

import hashlib
import io
import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import torch as th

from sb3_hfql.files.export import _array_digest, _canonical, _signature


def export_arrays(npz_path: Path) -> dict[str, np.ndarray]:
    """The policy's arrays of an export (its export id left out)."""
    with np.load(npz_path, allow_pickle=False) as data:
        return {name: data[name].copy() for name in data.files if name != "export_id"}


def resign(
    json_path: Path,
    npz_path: Path,
    arrays: dict[str, np.ndarray],
    document: dict[str, Any] | None = None,
    key: bytes | None = None,
) -> None:
    """Rewrite an export with ``arrays`` (and ``document``, default the file's own) and a manifest,
    export id array, signature (given ``key``) and checksum that all match them."""
    document = json.loads(json_path.read_text()) if document is None else dict(document)
    members: dict[str, Any] = dict(arrays)
    if "export_id" in document:
        members["export_id"] = np.frombuffer(bytes.fromhex(document["export_id"]), dtype=np.uint8)
    np.savez(npz_path, **members)
    document["arrays"] = {
        name: {"shape": list(a.shape), "dtype": a.dtype.name, "sha256": _array_digest(a)}
        for name, a in arrays.items()
    }
    document.pop("checksum", None)
    document.pop("signature", None)
    if key is not None:
        document["signature"] = {"algorithm": "HMAC-SHA256", "value": _signature(document, key)}
    document["checksum"] = hashlib.sha256(_canonical(document)).hexdigest()
    json_path.write_text(json.dumps(document))


def zip_state(zip_path: Path) -> dict[str, th.Tensor]:
    """The policy's state dict inside an SB3 zip."""
    with zipfile.ZipFile(zip_path) as archive:
        return th.load(io.BytesIO(archive.read("policy.pth")), weights_only=True)


def with_zip_state(source: Path, target: Path, state: dict[str, Any], data: bytes | None = None) -> Path:
    """A copy of an SB3 zip whose policy.pth holds ``state`` (and whose data is ``data``)."""
    buffer = io.BytesIO()
    th.save(state, buffer)
    with zipfile.ZipFile(source) as zin, zipfile.ZipFile(target, "w") as zout:
        for info in zin.infolist():
            content = zin.read(info.filename)
            if info.filename == "policy.pth":
                content = buffer.getvalue()
            elif info.filename == "data" and data is not None:
                content = data
            zout.writestr(info, content)
    return target


def rewrite_npz(npz_path: Path, arrays: dict[str, Any]) -> None:
    """Rewrite an export's NPZ with ``arrays`` and its own export id, leaving the JSON alone."""
    with np.load(npz_path, allow_pickle=False) as data:
        export_id = data["export_id"].copy()
    np.savez(npz_path, export_id=export_id, **arrays)
