"""Pickle-free export and import of HFQL models (JSON + NPZ).

Export format (version 2; version 1 files are still read)
---------------------------------------------------------
``model.export("run/hfql_mcc")`` writes two files side by side:

- ``hfql_mcc.npz``: every buffer of the policy (the rule geometry, q, the statistics, the
  random states, ...) as plain numeric arrays (``np.savez``), plus ``export_id``: 16 random
  bytes that name this export;
- ``hfql_mcc.json``: what the arrays mean and what is needed to use them: the format name and
  version, the ``export_id`` (hex), the observation and action spaces (Box: low/high/shape/
  dtype; Discrete: n/start; MultiDiscrete: nvec/start/shape/dtype; MultiBinary: shape; Tuple:
  its components), the hyperparameters HFQL's constructor takes, the training
  counters, a manifest of the arrays (shape, dtype, sha256 of the bytes), optionally a
  ``signature`` (HMAC-SHA256 under a key, of the document without checksum and signature) and
  a ``checksum``: the sha256 of the rest of the JSON document in canonical form (sorted keys,
  no whitespace).

Both files are written to temporaries beside them, fsynced, and renamed into place under an
exclusive lock on the folder (:mod:`sb3_hfql.files.atomic`), NPZ first; a reader checks that
the two export ids agree, so it never loads a mixed or partial pair.

``HFQL.from_export(path)`` (path with or without the suffix) reads the JSON (at most
``MAX_JSON_BYTES``), checks the checksum (and the signature, given a ``key``), builds an empty
model from the hyperparameters (the constructor's checks and the rule base's memory cap),
checks the manifest against that model's buffers, reads each array with its size capped
before it is decompressed (:mod:`sb3_hfql.files.bounded_npz`), checks its sha256 and proves the
rule base with :func:`~sb3_hfql.rulebase.validate.validate_rule_base` before any kernel sees
it. Anything wrong raises a ValueError that names the problem. Nothing in either file is
executed or unpickled. The checksum detects accidents (truncation, bit flips, hand edits); it
does not prove who wrote a file, since anyone can recompute it: the signature does, for
whoever holds the key. Editing a hyperparameter by hand requires ``verify_checksum=False``
(the structural checks still run).
"""

from __future__ import annotations

import contextlib
import hashlib
import hmac
import json
import math
import os
import secrets
import stat
import time
from collections.abc import Mapping
from pathlib import Path
from typing import IO, Any

import numpy as np
import torch as th
from gymnasium import spaces

from sb3_hfql.config import DETECT_ANGLES, hyperparameter_names
from sb3_hfql.files import atomic as atomic_files
from sb3_hfql.files import bounded_npz
from sb3_hfql.learning.locking import rule_base_lock
from sb3_hfql.rulebase.validate import RuleBaseError, validate_rule_base
from sb3_hfql.version import __version__

FORMAT_NAME = "sb3-hfql-export"
FORMAT_VERSION = 2
READABLE_VERSIONS = (1, 2)
MAX_JSON_BYTES = 16 * 1024 * 1024  # an export's JSON holds spaces, settings and a manifest: far less
MAX_JSON_DEPTH = 32
EXPORT_ID_ARRAY = "export_id"
EXPORT_ID_BYTES = 16
MAX_EXPORT_MEMBERS = 64  # arrays an NPZ may list before its export id is read (a policy has 16)
READ_ATTEMPTS = 5
SIGNATURE_ALGORITHM = "HMAC-SHA256"

_BOX_DTYPES = {
    "float16",
    "float32",
    "float64",
    "int8",
    "int16",
    "int32",
    "int64",
    "uint8",
    "uint16",
    "uint32",
    "uint64",
}
_ARRAY_DTYPES = {"float64", "float32", "int64", "int32", "uint8", "bool"}


# -- helpers ----------------------------------------------------------------------------------
def export_paths(path: str | os.PathLike) -> tuple[Path, Path]:
    """(json, npz) paths of an export given either file or their common stem."""
    p = Path(path)
    if p.suffix in (".json", ".npz"):
        p = p.with_suffix("")
    return p.with_name(p.name + ".json"), p.with_name(p.name + ".npz")


def _canonical(document: Mapping) -> bytes:
    return json.dumps(
        document, sort_keys=True, separators=(",", ":"), ensure_ascii=True, allow_nan=False
    ).encode()


def _array_digest(array: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(array).tobytes()).hexdigest()


def _float_list(values: np.ndarray) -> list:
    """Floats for JSON: infinities as the strings "inf" / "-inf" (JSON has no infinity)."""
    out: list = []
    for v in np.asarray(values, dtype=np.float64).ravel().tolist():
        out.append(v if math.isfinite(v) else ("inf" if v > 0 else "-inf" if v < 0 else "nan"))
    return out


def _parse_float_list(values: Any, what: str) -> np.ndarray:
    if not isinstance(values, list):
        raise ValueError(f"{what} must be a list of numbers, got {type(values).__name__}")
    out = []
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, float, str)):
            raise ValueError(f"{what} holds {v!r}, which is not a number")
        if isinstance(v, str):
            if v not in ("inf", "-inf"):
                raise ValueError(f"{what} holds the string {v!r}; only 'inf' and '-inf' are allowed")
            v = float(v)
        out.append(float(v))
    return np.asarray(out, dtype=np.float64)


def _jsonable(value: Any, what: str) -> Any:
    """A JSON-able copy of a hyperparameter value (tuples become lists), or a ValueError."""
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        if not math.isfinite(float(value)):
            raise ValueError(f"cannot export {what} = {value!r}: only finite numbers are exportable")
        return float(value)
    if isinstance(value, np.ndarray):
        return [_jsonable(v, what) for v in value.tolist()]
    if isinstance(value, (list, tuple)):
        return [_jsonable(v, what) for v in value]
    if isinstance(value, Mapping):
        out = {}
        for key, v in value.items():
            if not isinstance(key, str):
                raise ValueError(f"cannot export {what}: its key {key!r} is not a string")
            out[key] = _jsonable(v, f"{what}[{key!r}]")
        return out
    raise ValueError(
        f"cannot export {what} = {value!r} ({type(value).__name__}): only numbers, strings, lists and "
        f"dicts of them can be written without pickle"
    )


def describe_space(space: spaces.Space) -> dict:
    """A JSON description of a Box, Discrete, MultiDiscrete or MultiBinary space, or of a Tuple of
    Discrete, MultiDiscrete and MultiBinary spaces (the tabular observations)."""
    if isinstance(space, spaces.Box):
        return {
            "type": "Box",
            "low": _float_list(space.low),
            "high": _float_list(space.high),
            "shape": list(space.shape),
            "dtype": np.dtype(space.dtype).name,
        }
    if isinstance(space, spaces.Discrete):
        return {"type": "Discrete", "n": int(space.n), "start": int(space.start)}
    if isinstance(space, spaces.MultiDiscrete):
        return {
            "type": "MultiDiscrete",
            "nvec": [int(n) for n in np.asarray(space.nvec).ravel()],
            "start": [int(n) for n in np.asarray(space.start).ravel()],
            "shape": list(space.shape),
            "dtype": np.dtype(space.dtype).name,
        }
    if isinstance(space, spaces.MultiBinary):
        return {"type": "MultiBinary", "shape": list(space.shape)}
    if isinstance(space, spaces.Tuple) and all(
        isinstance(component, _TUPLE_COMPONENTS) for component in space.spaces
    ):
        return {"type": "Tuple", "spaces": [describe_space(component) for component in space.spaces]}
    raise ValueError(
        f"cannot export a {type(space).__name__} space ({space}); HFQL uses Box, Discrete, MultiDiscrete "
        f"and MultiBinary spaces and Tuples of the last three"
    )


_TUPLE_COMPONENTS = (spaces.Discrete, spaces.MultiDiscrete, spaces.MultiBinary)
# Entries a MultiDiscrete's nvec or a MultiBinary's shape, or components a Tuple, may hold in an
# export: far more inputs than any table the memory cap lets through (2 values per input already
# give 2**64 cells at 64 inputs).
MAX_SPACE_ENTRIES = 4096
_INT_DTYPES = {"int8", "int16", "int32", "int64", "uint8", "uint16", "uint32", "uint64"}


def _parse_shape(shape: Any, what: str) -> list[int]:
    if (
        not isinstance(shape, list)
        or not shape
        or len(shape) > MAX_JSON_DEPTH
        or not all(isinstance(s, int) and not isinstance(s, bool) and s > 0 for s in shape)
    ):
        raise ValueError(f"{what}.shape must be a list of positive integers, got {shape!r}"[:300])
    if math.prod(shape) > MAX_SPACE_ENTRIES:
        raise ValueError(f"{what}.shape {shape} holds more than {MAX_SPACE_ENTRIES} entries")
    return shape


def _parse_int_list(values: Any, size: int, what: str, low: int | None = None) -> list[int]:
    if not isinstance(values, list) or len(values) != size:
        raise ValueError(f"{what} must be a list of {size} integers, got {values!r}"[:300])
    for v in values:
        if not isinstance(v, int) or isinstance(v, bool) or (low is not None and v < low):
            bound = "" if low is None else f" >= {low}"
            raise ValueError(f"{what} must hold integers{bound}, got {v!r}"[:300])
    return values


def _tabular_space_from_description(description: Mapping, kind: Any, what: str) -> spaces.Space | None:
    """A MultiDiscrete, MultiBinary or Tuple space from its description; None for other types."""
    if kind == "MultiDiscrete":
        shape = _parse_shape(description.get("shape"), what)
        size = math.prod(shape)
        nvec = _parse_int_list(description.get("nvec"), size, f"{what}.nvec", low=1)
        start = _parse_int_list(description.get("start", [0] * size), size, f"{what}.start")
        dtype = description.get("dtype", "int64")
        if dtype not in _INT_DTYPES:
            raise ValueError(f"{what}.dtype must be one of {sorted(_INT_DTYPES)}, got {dtype!r}")
        info = np.iinfo(np.dtype(dtype))
        if any(s < info.min or s + n - 1 > info.max for s, n in zip(start, nvec, strict=True)):
            raise ValueError(f"{what}: a value of nvec/start does not fit in {dtype}")
        return spaces.MultiDiscrete(
            np.asarray(nvec, dtype=dtype).reshape(shape),
            dtype=dtype,
            start=np.asarray(start, dtype=dtype).reshape(shape),
        )
    if kind == "MultiBinary":
        shape = _parse_shape(description.get("shape"), what)
        return spaces.MultiBinary(shape if len(shape) > 1 else shape[0])
    if kind == "Tuple":
        parts = description.get("spaces")
        if not isinstance(parts, list) or not 0 < len(parts) <= MAX_SPACE_ENTRIES:
            raise ValueError(f"{what}.spaces must be a list of 1 to {MAX_SPACE_ENTRIES} space descriptions")
        components = []
        for k, part in enumerate(parts):
            if not isinstance(part, Mapping) or part.get("type") not in (
                "Discrete",
                "MultiDiscrete",
                "MultiBinary",
            ):
                raise ValueError(
                    f"{what}.spaces[{k}] must describe a Discrete, MultiDiscrete or MultiBinary space"
                )
            components.append(space_from_description(part, f"{what}.spaces[{k}]"))
        return spaces.Tuple(components)
    return None


def space_from_description(description: Any, what: str) -> spaces.Space:
    """Rebuild a space from :func:`describe_space` output, validating every field."""
    if not isinstance(description, Mapping):
        raise ValueError(f"{what} must be an object describing a space")
    kind = description.get("type")
    if kind == "Discrete":
        n, start = description.get("n"), description.get("start", 0)
        if not isinstance(n, int) or isinstance(n, bool) or n < 1:
            raise ValueError(f"{what}.n must be a positive integer, got {n!r}")
        if not isinstance(start, int) or isinstance(start, bool):
            raise ValueError(f"{what}.start must be an integer, got {start!r}")
        return spaces.Discrete(n, start=start)
    if kind == "Box":
        shape = description.get("shape")
        if (
            not isinstance(shape, list)
            or not shape
            or not all(isinstance(s, int) and not isinstance(s, bool) and s > 0 for s in shape)
        ):
            raise ValueError(f"{what}.shape must be a list of positive integers, got {shape!r}")
        dtype = description.get("dtype")
        if dtype not in _BOX_DTYPES:
            raise ValueError(f"{what}.dtype must be one of {sorted(_BOX_DTYPES)}, got {dtype!r}")
        size = math.prod(shape)  # a Python int: no overflow however large
        low = _parse_float_list(description.get("low"), f"{what}.low")
        high = _parse_float_list(description.get("high"), f"{what}.high")
        if low.size != size or high.size != size:
            raise ValueError(f"{what}.low and .high must hold {size} values for shape {shape}")
        if (low > high).any():
            raise ValueError(f"{what}.low exceeds .high somewhere")
        kind_dtype = np.dtype(dtype)
        if kind_dtype.kind == "f" and not np.array_equal(
            low.astype(kind_dtype).astype(np.float64), low, equal_nan=True
        ):
            raise ValueError(f"{what}.low holds values that a {dtype} space cannot represent")
        return spaces.Box(
            low.reshape(shape).astype(kind_dtype), high.reshape(shape).astype(kind_dtype), dtype=kind_dtype
        )
    tabular = _tabular_space_from_description(description, kind, what)
    if tabular is not None:
        return tabular
    raise ValueError(
        f"{what}.type must be 'Box', 'Discrete', 'MultiDiscrete', 'MultiBinary' or 'Tuple', got {kind!r}"[
            :300
        ]
    )


def spaces_equal(a: spaces.Space, b: spaces.Space) -> bool:
    """Whether two spaces are the same (type, shape, dtype, bounds or n/start, components)."""
    if type(a) is not type(b):
        return False
    if isinstance(a, spaces.Discrete):
        return a.n == b.n and a.start == b.start  # type: ignore[attr-defined]
    if isinstance(a, spaces.Tuple):
        return len(a.spaces) == len(b.spaces) and all(  # type: ignore[attr-defined]
            spaces_equal(x, y)
            for x, y in zip(a.spaces, b.spaces, strict=True)  # type: ignore[attr-defined]
        )
    if isinstance(a, (spaces.MultiDiscrete, spaces.MultiBinary)):
        return a == b and np.dtype(a.dtype) == np.dtype(b.dtype)
    assert isinstance(a, spaces.Box) and isinstance(b, spaces.Box)
    return (
        a.shape == b.shape
        and np.dtype(a.dtype) == np.dtype(b.dtype)
        and np.array_equal(a.low, b.low)
        and np.array_equal(a.high, b.high)
    )


# -- export ---
def export_model(model: Any, path: str | os.PathLike, key: bytes | str | None = None) -> tuple[Path, Path]:
    """Write ``model`` as ``<path>.json`` and ``<path>.npz``, atomically as a pair; returns both paths.

    :param key: sign the export with HMAC-SHA256 under this key (see :func:`signing_key`)
    """
    json_path, npz_path = export_paths(path)
    secret = None if key is None else signing_key(key)
    with rule_base_lock(model):  # learn in another thread changes the rule base only under it
        document, arrays = _snapshot(model, secret)
    text = json.dumps(document, indent=2, sort_keys=True, allow_nan=False) + "\n"

    folder = json_path.parent
    folder.mkdir(parents=True, exist_ok=True)
    atomic_files.remove_stale_temporaries(folder, finish=finish_interrupted_export)
    with atomic_files.written_temporary(npz_path) as (npz_temporary, file):
        members: dict[str, Any] = {EXPORT_ID_ARRAY: _id_array(document["export_id"]), **arrays}
        np.savez(file, **members)
    try:
        with atomic_files.written_temporary(json_path) as (json_temporary, file):
            file.write(text.encode("ascii"))
        try:
            _commit_pair(npz_temporary, npz_path, json_temporary, json_path)
        finally:
            atomic_files.release(json_temporary)
    finally:
        npz_temporary.unlink(missing_ok=True)
        atomic_files.release(npz_temporary)
    return json_path, npz_path


def _snapshot(model: Any, secret: bytes | None) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The export's JSON document and its arrays (copies), as the model is now."""
    policy = model.policy
    hyperparameters: dict[str, Any] = {}
    notes = []
    for name in hyperparameter_names(type(model)):
        if not hasattr(model, name):
            continue
        value = getattr(model, name)
        if name == "learning_rate" and callable(value):
            value = float(model.lr_schedule(model._current_progress_remaining))
            notes.append(
                "learning_rate was a schedule; its current value was exported as a constant learning rate"
            )
        if name == "grid":
            value = list(policy.grid)  # the grid actually built (None means a default)
        if name == "seed" and value is not None:
            value = int(value)
        if name == "observation_bounds" and model.measured_observation_bounds is not None:
            value = [list(side) for side in model.measured_observation_bounds]
            notes.append(
                "observation_bounds holds the bounds the model measured (it was None or 'auto', or left inputs unbounded)"
            )
        if name == "angle_inputs" and value == DETECT_ANGLES:  # what it found: None, or the pairs
            value = model.detected_angle_pairs or None
            if value:
                notes.append("angle_inputs holds the (cos, sin) pairs the model detected (it was 'detect')")
        hyperparameters[name] = _jsonable(value, name)

    state = policy.state_dict()
    arrays = {name: tensor.detach().cpu().numpy().copy() for name, tensor in state.items()}
    manifest = {}
    for name, array in arrays.items():
        if array.dtype.name not in _ARRAY_DTYPES:
            raise ValueError(
                f"policy buffer {name!r} has dtype {array.dtype}, which the export format cannot hold"
            )
        manifest[name] = {
            "shape": list(array.shape),
            "dtype": array.dtype.name,
            "sha256": _array_digest(array),
        }

    export_id = secrets.token_hex(EXPORT_ID_BYTES)
    document: dict[str, Any] = {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "export_id": export_id,
        "sb3_hfql_version": __version__,
        "algorithm": type(model).__name__,
        "observation_space": describe_space(model.observation_space),
        "action_space": describe_space(model.action_space),
        "hyperparameters": hyperparameters,
        "training": {
            "num_timesteps": int(model.num_timesteps),
            "episode_num": int(getattr(model, "_episode_num", 0)),
            "n_rules": int(policy.n_rules),
            "n_envs": int(getattr(model, "n_envs", 1) or 1),
            # predict(deterministic=False) explores at this rate, as the model it was exported from
            "exploration_rate": float(model.exploration_rate),
        },
        "arrays": manifest,
        "notes": notes,
    }
    if secret is not None:
        document["signature"] = {"algorithm": SIGNATURE_ALGORITHM, "value": _signature(document, secret)}
    document["checksum"] = hashlib.sha256(_canonical(document)).hexdigest()
    return document, arrays


def _commit_pair(npz_temporary: Path, npz_path: Path, json_temporary: Path, json_path: Path) -> None:
    """Rename both temporaries into place under the folder lock, so that concurrent exporters
    to one path never leave a mixed pair; once the NPZ is in place the JSON follows it."""
    folder = json_path.parent
    npz_replaced = False
    try:
        with atomic_files.folder_lock(folder):
            os.replace(npz_temporary, npz_path)
            npz_replaced = True
            os.replace(json_temporary, json_path)
    except BaseException:
        if npz_replaced:  # interrupted between the renames: finish the pair rather than mix it
            with contextlib.suppress(OSError):
                os.replace(json_temporary, json_path)
        json_temporary.unlink(missing_ok=True)
        raise
    atomic_files.sync_folder(folder)


def finish_interrupted_export(temporary: Path, target: Path) -> bool:
    """Cleanup hook of :func:`atomic_files.remove_stale_temporaries`: a dead exporter's JSON whose
    NPZ is already in place (it was killed between its two renames) is renamed into place too,
    if this user owns both files, the JSON's checksum holds, and the NPZ in place carries its
    export id and every array's SHA-256 from its manifest."""
    if target.suffix != ".json":
        return False
    try:
        document = _parse_document(_read_capped(temporary, MAX_JSON_BYTES), temporary, verify_checksum=True)
        uid = atomic_files.current_user()
        with _open_regular(target.with_suffix(".npz")) as file:
            owners = {os.fstat(file.fileno()).st_uid, os.lstat(temporary).st_uid}
            if uid is not None and owners != {uid}:
                return False
            if document.get("export_id") is None or document["export_id"] != _npz_export_id(file):
                return False
            if not _npz_matches_manifest(file, document.get("arrays"), os.fstat(file.fileno()).st_size):
                return False
    except (ValueError, OSError):
        return False
    os.replace(temporary, target)
    return True


def _npz_matches_manifest(file: IO[bytes], manifest: Any, size: int) -> bool:
    """Whether the open NPZ holds exactly the manifest's arrays, each with its SHA-256."""
    if not isinstance(manifest, Mapping):
        return False
    expected: dict[str, tuple[tuple[int, ...], Any]] = {
        EXPORT_ID_ARRAY: ((EXPORT_ID_BYTES,), np.dtype(np.uint8))
    }
    total = 0
    for name, entry in manifest.items():
        shape = entry.get("shape") if isinstance(entry, Mapping) else None
        dtype = entry.get("dtype") if isinstance(entry, Mapping) else None
        if (
            dtype not in _ARRAY_DTYPES
            or not isinstance(shape, list)
            or not all(isinstance(n, int) and 0 <= n <= size for n in shape)
        ):
            return False
        total += math.prod(shape) * np.dtype(dtype).itemsize
        if total > size:  # np.savez stores uncompressed: more data than bytes is a lie
            return False
        expected[name] = (tuple(shape), np.dtype(dtype))
    try:
        file.seek(0)
        arrays = bounded_npz.read_members(file, expected)
    except bounded_npz.NpzError:
        return False
    return all(_array_digest(arrays[name]) == manifest[name].get("sha256") for name in manifest)


# -- signing ----------------------------------------------------------------------------------
def signing_key(key: Any) -> bytes:
    """An HMAC key as bytes: bytes as given, text as UTF-8; at least one byte."""
    if isinstance(key, str):
        key = key.encode("utf-8")
    if not isinstance(key, (bytes, bytearray, memoryview)):
        raise ValueError(f"key must be bytes or str, got {type(key).__name__}")
    key = bytes(key)
    if not key:
        raise ValueError("key is empty; give the secret shared by whoever exports and loads the file")
    return key


def _signature(document: Mapping, key: bytes) -> str:
    """HMAC-SHA256 of the document without its checksum and signature, in canonical form. The
    manifest holds every array's sha256 and the export id, so this signs the NPZ too."""
    body = {name: value for name, value in document.items() if name not in ("checksum", "signature")}
    return hmac.new(key, _canonical(body), hashlib.sha256).hexdigest()


def _check_signature(document: Mapping, key: bytes, json_path: Path) -> None:
    signature = document.get("signature")
    if not isinstance(signature, Mapping) or not isinstance(signature.get("value"), str):
        raise ValueError(
            f"{json_path} is not signed, but a key was given: it was exported without key=..., or "
            f"someone removed its signature; load it without a key only if you trust where it came from"
        )
    if signature.get("algorithm") != SIGNATURE_ALGORITHM:
        raise ValueError(
            f"{json_path} is signed with {signature.get('algorithm')!r}; this sb3-hfql checks "
            f"{SIGNATURE_ALGORITHM!r} signatures"
        )
    if not hmac.compare_digest(
        signature["value"].encode("ascii", "replace"), _signature(document, key).encode()
    ):
        raise ValueError(
            f"{json_path}: the signature does not match: the file was changed after it was signed, or "
            f"signed with another key; do not load it"
        )


# -- import -----------------------------------------------------------------------------------
def _reject_constant(name: str):
    raise ValueError(f"the JSON holds the non-standard constant {name}; exports contain only finite numbers")


def _open_regular(path: Path) -> IO[bytes]:
    """``path`` opened for reading, refused (ValueError) unless it is a regular file; never blocks
    on a FIFO."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except FileNotFoundError:
        raise
    except OSError as error:
        raise ValueError(f"cannot open {path}: {error.strerror}") from None
    mode = os.fstat(fd).st_mode
    if not stat.S_ISREG(mode):
        os.close(fd)
        if stat.S_ISDIR(mode):
            raise ValueError(f"{path} is a folder, not an export file")
        raise ValueError(f"{path} is not a regular file (a FIFO, device or socket?); not an sb3-hfql export")
    return os.fdopen(fd, "rb")


def _read_capped(path: Path, limit: int) -> bytes:
    with _open_regular(path) as file:
        data = file.read(limit + 1)
    if len(data) > limit:
        raise ValueError(f"{path} is larger than {limit:,} bytes; not an sb3-hfql export")
    return data


def _check_depth(document: Any, json_path: Path) -> None:
    """Refuse nesting deeper than MAX_JSON_DEPTH (walked without recursion)."""
    stack = [(document, 1)]
    while stack:
        value, depth = stack.pop()
        if depth > MAX_JSON_DEPTH:
            raise ValueError(f"{json_path} nests deeper than {MAX_JSON_DEPTH} levels; not an sb3-hfql export")
        children = value.values() if isinstance(value, dict) else value if isinstance(value, list) else ()
        stack.extend((child, depth + 1) for child in children)


def _parse_document(raw: bytes, json_path: Path, verify_checksum: bool, key: bytes | None = None) -> dict:
    """An export's JSON, checked: format, version, checksum, signature (when a key is given)."""
    try:
        document = json.loads(raw.decode("utf-8"), parse_constant=_reject_constant)
    except RecursionError:
        raise ValueError(f"{json_path} nests too deeply; not an sb3-hfql export") from None
    except (UnicodeDecodeError, ValueError) as error:  # JSONDecodeError, and ints of too many digits
        raise ValueError(f"{json_path} is not valid JSON (truncated or edited?): {error}") from None
    _check_depth(document, json_path)
    if not isinstance(document, dict) or document.get("format") != FORMAT_NAME:
        raise ValueError(f"{json_path} is not an sb3-hfql export (its 'format' is not {FORMAT_NAME!r})")
    version = document.get("format_version")
    if version not in READABLE_VERSIONS:
        raise ValueError(
            f"{json_path} has format version {version!r}; this sb3-hfql reads versions "
            f"{list(READABLE_VERSIONS)}"
        )
    checksum = document.get("checksum")
    if verify_checksum:
        body = {key: value for key, value in document.items() if key != "checksum"}
        if not isinstance(checksum, str) or hashlib.sha256(_canonical(body)).hexdigest() != checksum:
            raise ValueError(
                f"{json_path}: checksum mismatch: the JSON was edited or corrupted after export "
                f"(pass verify_checksum=False to load a deliberately edited file)"
            )
    if key is not None:
        _check_signature(document, key, json_path)
    for name in ("observation_space", "action_space", "hyperparameters", "arrays", "training"):
        if not isinstance(document.get(name), dict):
            raise ValueError(f"{json_path}: '{name}' is missing or not an object")
    export_id = document.get("export_id")
    if version >= 2 and (
        not isinstance(export_id, str)
        or len(export_id) != 2 * EXPORT_ID_BYTES
        or any(c not in "0123456789abcdef" for c in export_id)
    ):
        raise ValueError(
            f"{json_path}: 'export_id' must be {2 * EXPORT_ID_BYTES} hex digits, got {export_id!r}"
        )
    return document


def read_document(json_path: Path, verify_checksum: bool = True, key: Any = None) -> dict:
    """Parse and check an export's JSON (size, format, version, checksum, signature)."""
    secret = None if key is None else signing_key(key)
    return _parse_document(_read_capped(json_path, MAX_JSON_BYTES), json_path, verify_checksum, secret)


def _id_array(export_id: str) -> np.ndarray:
    return np.frombuffer(bytes.fromhex(export_id), dtype=np.uint8).copy()


def _npz_export_id(file: IO[bytes]) -> str | None:
    """The export id an open NPZ carries (None for a version-1 file, which has none)."""
    with bounded_npz.open_archive(file, MAX_EXPORT_MEMBERS) as archive:
        if f"{EXPORT_ID_ARRAY}.npy" not in archive.namelist():
            return None
        array = bounded_npz.read_member(archive, EXPORT_ID_ARRAY, (EXPORT_ID_BYTES,), np.uint8)
    return bytes(array).hex()


def _read_pair(
    json_path: Path, npz_path: Path, verify_checksum: bool, key: bytes | None
) -> tuple[dict, IO[bytes]]:
    """The JSON document and the open NPZ of one export: their export ids agree. Both are opened
    under the folder's shared lock (exporters rename under its exclusive lock); where that lock
    is unavailable, or a writer died between its renames, ids that differ are retried, then a
    finished temporary of a dead writer is looked for, then a ValueError."""
    found: str | None = None
    wanted: str | None = None
    for attempt in range(READ_ATTEMPTS):
        if attempt:
            time.sleep(0.02 * 2**attempt)
        with atomic_files.folder_lock(json_path.parent, shared=True):
            raw = _read_capped(json_path, MAX_JSON_BYTES)
            if not npz_path.exists():
                raise FileNotFoundError(f"no array file {npz_path} beside the export's JSON")
            file = _open_regular(npz_path)
        try:
            document = _parse_document(raw, json_path, verify_checksum, key)
            wanted = document.get("export_id")
            found = _npz_export_id(file)
            if wanted == found:
                return document, file
        except bounded_npz.NpzError as error:
            file.close()
            raise ValueError(f"{npz_path}: {error}") from None
        except BaseException:
            file.close()
            raise
        file.close()
    try:  # only a temporary of the NPZ's owner can be its JSON (no one else could plant it)
        npz_owner = npz_path.stat().st_uid
    except OSError:
        npz_owner = -1
    for temporary, target in atomic_files.stale_temporaries(json_path.parent, owner=npz_owner):
        if target == json_path and found is not None:
            try:
                document = _parse_document(
                    _read_capped(temporary, MAX_JSON_BYTES), temporary, verify_checksum, key
                )
            except ValueError:
                continue
            if document.get("export_id") == found:  # its NPZ is in place: the export was complete
                file = _open_regular(npz_path)
                if _npz_export_id(file) == found:
                    return document, file
                file.close()
    raise ValueError(
        f"{json_path} and {npz_path} belong to different exports (export ids {wanted} and {found}): the "
        f"export changed while it was read ({READ_ATTEMPTS} tries); read it again when the writer is done"
    )


def _checked_manifest(manifest: Mapping, reference: Mapping[str, np.ndarray], json_path: Path) -> dict:
    """The manifest's entries, which must list exactly the policy's buffers with their shapes and
    dtypes: checked before any array is read, so that no declared size goes unchecked."""
    names, expected = set(manifest), set(reference)
    if names != expected:
        raise ValueError(
            f"{json_path}: the manifest's arrays are not this policy's buffers (missing "
            f"{sorted(expected - names)}, unexpected {sorted(names - expected)[:10]})"
        )
    for name, ref in reference.items():
        entry = manifest[name]
        if not isinstance(entry, Mapping):
            raise ValueError(f"{json_path}: manifest entry for {name!r} is not an object")
        if entry.get("dtype") != ref.dtype.name:
            raise ValueError(
                f"{json_path}: array {name!r} has dtype {entry.get('dtype')!r} in the manifest; "
                f"this policy needs {ref.dtype.name}"
            )
        if entry.get("shape") != list(ref.shape):
            raise ValueError(
                f"{json_path}: array {name!r} has shape {entry.get('shape')!r} in the manifest, but the "
                f"rule base the hyperparameters describe needs {list(ref.shape)}"
            )
        digest = entry.get("sha256")
        if not isinstance(digest, str) or len(digest) != 64:
            raise ValueError(f"{json_path}: manifest entry for {name!r} has no sha256")
    return dict(manifest)


def read_arrays(
    file: IO[bytes], npz_path: Path, manifest: Mapping, reference: Mapping[str, np.ndarray], with_id: bool
) -> dict[str, np.ndarray]:
    """The policy's arrays from the open NPZ, each read with its size capped by ``reference`` and
    checked against its sha256 in the (already checked) manifest."""
    expected: dict[str, tuple[tuple[int, ...], Any]] = {
        name: (ref.shape, ref.dtype) for name, ref in reference.items()
    }
    if with_id:
        expected[EXPORT_ID_ARRAY] = ((EXPORT_ID_BYTES,), np.dtype(np.uint8))
    try:
        arrays = bounded_npz.read_members(file, expected)
    except bounded_npz.NpzError as error:
        raise ValueError(f"{npz_path}: {error}") from None
    arrays.pop(EXPORT_ID_ARRAY, None)
    for name, array in arrays.items():
        if _array_digest(array) != manifest[name]["sha256"]:
            raise ValueError(
                f"{npz_path}: array {name!r} does not match its sha256 in the manifest (edited or corrupted)"
            )
    return arrays


def _model_from_document(cls, document: dict, env: Any, hyper_override: Mapping | None = None):
    """An empty model from the JSON: every hyperparameter passes the constructor's checks and the
    rule base's memory cap before any array is read."""
    observation_space = space_from_description(document["observation_space"], "observation_space")
    action_space = space_from_description(document["action_space"], "action_space")
    allowed = set(hyperparameter_names(cls))
    hyperparameters = dict(document["hyperparameters"])
    unknown = sorted(set(hyperparameters) - allowed)
    if unknown:
        raise ValueError(f"the export has hyperparameters {unknown} that this HFQL does not take")
    if isinstance(hyperparameters.get("grid"), list):
        hyperparameters["grid"] = tuple(hyperparameters["grid"])
    bounds = hyperparameters.get("observation_bounds")
    if isinstance(bounds, list):
        hyperparameters["observation_bounds"] = tuple(bounds)
    if hyperparameters.get("policy_kwargs") is None:
        hyperparameters.pop("policy_kwargs", None)
    hyperparameters.setdefault("angle_inputs", None)  # 0.2 exported none: every input as it is
    hyperparameters.update(hyper_override or {})
    try:
        if env is not None:
            model = cls("FuzzyPolicy", env, _init_setup_model=False, **hyperparameters)
            if not spaces_equal(model.observation_space, observation_space) or not spaces_equal(
                model.action_space, action_space
            ):
                raise ValueError(
                    f"the env's spaces ({model.observation_space}, {model.action_space}) differ from the "
                    f"exported model's ({observation_space}, {action_space})"
                )
        else:
            model = cls("FuzzyPolicy", None, _init_setup_model=False, **hyperparameters)
            model.observation_space = observation_space
            model.action_space = action_space
            model.n_envs = _counter(document["training"], "n_envs", 1, low=1)
        model._setup_model()
    except (TypeError, KeyError) as error:
        raise ValueError(f"the exported hyperparameters do not build a model: {error}") from None
    return model


def _counter(training: Mapping, key: str, default: int, low: int = 0) -> int:
    value = training.get(key, default)
    if not isinstance(value, int) or isinstance(value, bool) or not low <= value < 2**63:
        raise ValueError(f"training.{key} must be a whole number in [{low}, 2**63), got {value!r}")
    return value


def load_export(cls, path: str | os.PathLike, env: Any = None, verify_checksum: bool = True, key: Any = None):
    """Load ``<path>.json`` + ``<path>.npz`` into a new ``cls`` (HFQL) model, unpickling nothing.

    Order: the JSON (size-capped, checksum, signature if ``key``), the NPZ's export id against the
    JSON's, an empty model from the hyperparameters (the constructor's checks, the memory cap),
    the manifest against that model's buffers, the arrays (sizes capped before reading, sha256),
    :func:`~sb3_hfql.rulebase.validate.validate_rule_base`, and only then the policy's buffers.
    """
    json_path, npz_path = export_paths(path)
    secret = None if key is None else signing_key(key)
    document, file = _read_pair(json_path, npz_path, verify_checksum, secret)
    with file:
        model = _model_from_document(cls, document, env)
        reference = model.policy.numpy_state()
        manifest = _checked_manifest(document["arrays"], reference, json_path)
        arrays = read_arrays(file, npz_path, manifest, reference, with_id=document["format_version"] >= 2)
    try:
        validate_rule_base(arrays, reference, model.policy.layout)
    except RuleBaseError as error:
        raise ValueError(f"{npz_path}: {error} (a corrupted or crafted file; re-export the model)") from None
    model.policy.load_state_dict({name: th.from_numpy(array) for name, array in arrays.items()})
    training = document["training"]
    model.num_timesteps = _counter(training, "num_timesteps", 0)
    model._episode_num = _counter(training, "episode_num", 0)
    rate = training.get("exploration_rate", model.exploration_rate)  # absent from older exports
    if not isinstance(rate, (int, float)) or isinstance(rate, bool) or not 0.0 <= rate <= 1.0:
        raise ValueError(f"training.exploration_rate must be a number in [0, 1], got {rate!r}")
    model.exploration_rate = float(rate)
    model.policy.exploration_rate = float(rate)
    return model


__all__ = [
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "READABLE_VERSIONS",
    "describe_space",
    "export_model",
    "export_paths",
    "finish_interrupted_export",
    "load_export",
    "read_arrays",
    "read_document",
    "signing_key",
    "space_from_description",
    "spaces_equal",
]
