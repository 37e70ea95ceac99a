"""Pickle-free export and import of HFQL models (JSON + NPZ).

Export format (version 1)
-------------------------
``model.export("run/hfql_mcc")`` writes two files side by side:

- ``hfql_mcc.npz``: every buffer of the policy (the rule geometry, q, the statistics, the
  random states, ...) as plain numeric arrays, written with ``np.savez`` and read back with
  ``np.load(allow_pickle=False)``;
- ``hfql_mcc.json``: what the arrays mean and what is needed to use them: the format name and
  version, the observation and action spaces (Box: low/high/shape/dtype; Discrete: n/start),
  the hyperparameters HFQL's constructor takes, the training counters, a manifest of the
  arrays (shape, dtype, sha256 of the bytes) and a ``checksum``: the sha256 of the rest of the
  JSON document in canonical form (sorted keys, no whitespace).

``HFQL.from_export(path)`` (path with or without the suffix) parses the JSON, checks the
checksum, rebuilds the spaces and an empty model from the hyperparameters, then checks
every array against the manifest and against the shapes and dtypes that model needs, that
floats are finite and that the rule hierarchy is consistent (indices in range), before any
kernel sees the arrays. Anything wrong raises a ValueError that names the problem. Nothing in
either file is executed or unpickled. Because the checksum covers the JSON, editing a
hyperparameter by hand requires ``verify_checksum=False`` (the structural checks still run).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces

from sb3_hfql.config import hyperparameter_names
from sb3_hfql.rulebase.geometry import N_CHILD_SLOTS, N_NODES, N_RULES
from sb3_hfql.version import __version__

FORMAT_NAME = "sb3-hfql-export"
FORMAT_VERSION = 1
_MAX_JSON_BYTES = 64 * 1024 * 1024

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
def _paths(path: str | os.PathLike) -> tuple[Path, Path]:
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
    """A JSON description of a Box or Discrete space."""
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
    raise ValueError(f"cannot export a {type(space).__name__} space; HFQL uses Box and Discrete spaces")


def space_from_description(description: Any, what: str) -> spaces.Space:
    """Rebuild a Box or Discrete space from :func:`describe_space` output, validating every field."""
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
        size = int(np.prod(shape))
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
    raise ValueError(f"{what}.type must be 'Box' or 'Discrete', got {kind!r}")


def spaces_equal(a: spaces.Space, b: spaces.Space) -> bool:
    """Whether two Box/Discrete spaces are the same (type, shape, dtype, bounds or n/start)."""
    if type(a) is not type(b):
        return False
    if isinstance(a, spaces.Discrete):
        return a.n == b.n and a.start == b.start  # type: ignore[attr-defined]
    assert isinstance(a, spaces.Box) and isinstance(b, spaces.Box)
    return (
        a.shape == b.shape
        and np.dtype(a.dtype) == np.dtype(b.dtype)
        and np.array_equal(a.low, b.low)
        and np.array_equal(a.high, b.high)
    )


# -- export -----------------------------------------------------------------------------------
def export_model(model: Any, path: str | os.PathLike) -> tuple[Path, Path]:
    """Write ``model`` as ``<path>.json`` and ``<path>.npz``; returns both paths."""
    json_path, npz_path = _paths(path)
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
            notes.append("observation_bounds holds the bounds the model measured (it was None or 'auto')")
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

    document: dict[str, Any] = {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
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
        },
        "arrays": manifest,
        "notes": notes,
    }
    document["checksum"] = hashlib.sha256(_canonical(document)).hexdigest()

    json_path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(npz_path, **arrays)
    json_path.write_text(json.dumps(document, indent=2, sort_keys=True, allow_nan=False) + "\n")
    return json_path, npz_path


# -- import -----------------------------------------------------------------------------------
def _reject_constant(name: str):
    raise ValueError(f"the JSON holds the non-standard constant {name}; exports contain only finite numbers")


def read_document(json_path: Path, verify_checksum: bool = True) -> dict:
    """Parse and check an export's JSON (format, version, checksum)."""
    if not json_path.is_file():
        raise FileNotFoundError(
            f"no export at {json_path} (expected {json_path.name} beside a .npz of arrays)"
        )
    if json_path.stat().st_size > _MAX_JSON_BYTES:
        raise ValueError(f"{json_path} is larger than {_MAX_JSON_BYTES} bytes; not an sb3-hfql export")
    try:
        document = json.loads(json_path.read_text(encoding="utf-8"), parse_constant=_reject_constant)
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ValueError(f"{json_path} is not valid JSON (truncated or edited?): {error}") from None
    if not isinstance(document, dict) or document.get("format") != FORMAT_NAME:
        raise ValueError(f"{json_path} is not an sb3-hfql export (its 'format' is not {FORMAT_NAME!r})")
    version = document.get("format_version")
    if version != FORMAT_VERSION:
        raise ValueError(
            f"{json_path} has format version {version!r}; this sb3-hfql reads version {FORMAT_VERSION}"
        )
    checksum = document.get("checksum")
    if verify_checksum:
        body = {key: value for key, value in document.items() if key != "checksum"}
        if not isinstance(checksum, str) or hashlib.sha256(_canonical(body)).hexdigest() != checksum:
            raise ValueError(
                f"{json_path}: checksum mismatch: the JSON was edited or corrupted after export "
                f"(pass verify_checksum=False to load a deliberately edited file)"
            )
    for key, kind in (
        ("observation_space", dict),
        ("action_space", dict),
        ("hyperparameters", dict),
        ("arrays", dict),
        ("training", dict),
    ):
        if not isinstance(document.get(key), kind):
            raise ValueError(f"{json_path}: '{key}' is missing or not an object")
    return document


def read_arrays(npz_path: Path, manifest: Mapping) -> dict[str, np.ndarray]:
    """Load the .npz without pickle and check it against the manifest (names, shapes, dtypes, sha256)."""
    if not npz_path.is_file():
        raise FileNotFoundError(f"no array file {npz_path} beside the export's JSON")
    if not zipfile.is_zipfile(npz_path):
        raise ValueError(f"{npz_path} is truncated or not a valid .npz (zip) file")
    arrays: dict[str, np.ndarray] = {}
    try:
        with np.load(npz_path, allow_pickle=False) as data:
            names = set(data.files)
            expected = set(manifest)
            if names != expected:
                missing, extra = sorted(expected - names), sorted(names - expected)
                raise ValueError(
                    f"{npz_path}: arrays do not match the manifest (missing {missing}, unexpected {extra})"
                )
            for name in sorted(names):
                arrays[name] = data[name]
    except ValueError as error:
        if "pickle" in str(error).lower() or "object arrays" in str(error).lower():
            raise ValueError(
                f"{npz_path} holds object (pickled) arrays; an export holds plain arrays only"
            ) from None
        if str(error).startswith(str(npz_path)):
            raise
        raise ValueError(f"{npz_path} is not a valid array file (truncated?): {error}") from None
    except (zipfile.BadZipFile, EOFError, OSError, KeyError) as error:
        raise ValueError(f"{npz_path} is truncated or not a valid .npz file: {error}") from None
    for name, array in arrays.items():
        entry = manifest[name]
        if not isinstance(entry, Mapping):
            raise ValueError(f"manifest entry for {name!r} is not an object")
        if array.dtype.name != entry.get("dtype") or array.dtype.name not in _ARRAY_DTYPES:
            raise ValueError(
                f"array {name!r} has dtype {array.dtype.name}, the manifest says {entry.get('dtype')!r}"
            )
        if list(array.shape) != entry.get("shape"):
            raise ValueError(
                f"array {name!r} has shape {list(array.shape)}, the manifest says {entry.get('shape')}"
            )
        if _array_digest(array) != entry.get("sha256"):
            raise ValueError(
                f"array {name!r} does not match its sha256 in the manifest (edited or corrupted)"
            )
    return arrays


def _check_rulebase(arrays: Mapping[str, np.ndarray], reference: Mapping[str, np.ndarray]) -> None:
    """Semantic checks so that no kernel can index out of bounds or compute with NaN."""
    for name in reference:
        if name not in arrays:
            raise ValueError(f"the export lacks the policy buffer {name!r}")
    for name in arrays:
        if name not in reference:
            raise ValueError(f"the export holds {name!r}, which this policy does not have")
    for name, ref in reference.items():
        array = arrays[name]
        if array.dtype != ref.dtype:
            raise ValueError(f"array {name!r} has dtype {array.dtype}, this policy needs {ref.dtype}")
        if array.shape != ref.shape:
            raise ValueError(
                f"array {name!r} has shape {array.shape}, but the rule base the hyperparameters describe "
                f"needs {ref.shape}"
            )
        if array.dtype.kind == "f" and not np.isfinite(array).all():
            where = np.argwhere(~np.isfinite(array))[0].tolist()
            raise ValueError(f"array {name!r} holds a non-finite value (NaN or infinity) at index {where}")
    for name in ("obs_low", "obs_high", "lattice_high", "candidate_actions", "root_shape", "root_strides"):
        if name in reference and not np.array_equal(arrays[name], reference[name]):
            raise ValueError(
                f"array {name!r} disagrees with the spaces and hyperparameters in the JSON "
                f"({arrays[name].ravel().tolist()[:6]} vs {reference[name].ravel().tolist()[:6]})"
            )

    counts, alive = arrays["counts"], arrays["alive"]
    capacity = alive.shape[0]
    n_roots = int(np.prod(arrays["root_shape"]))
    n_nodes, n_rules, slots = int(counts[N_NODES]), int(counts[N_RULES]), int(counts[N_CHILD_SLOTS])
    child_index, child_start, child_count = (
        arrays["child_index"],
        arrays["child_start"],
        arrays["child_count"],
    )
    if not n_roots <= n_nodes <= capacity:
        raise ValueError(f"counts: {n_nodes} nodes is outside [{n_roots}, {capacity}]")
    if not 0 <= slots <= child_index.shape[0]:
        raise ValueError(f"counts: {slots} child slots is outside [0, {child_index.shape[0]}]")
    if not np.isin(alive, (0, 1)).all():
        raise ValueError("array 'alive' must hold only 0 and 1")
    if alive[n_nodes:].any():
        raise ValueError("array 'alive' marks rules beyond the node count")
    if int(alive.sum()) != n_rules:
        raise ValueError(f"counts says {n_rules} rules but 'alive' marks {int(alive.sum())}")
    if (arrays["width"][:n_nodes] <= 0).any():
        raise ValueError("array 'width' must be positive for every node")
    if (arrays["weight"][:n_nodes] < 0).any() or (
        arrays["weight"][:n_nodes][alive[:n_nodes] == 1] <= 0
    ).any():
        raise ValueError("array 'weight' must be positive for every rule")
    top = arrays["lattice_high"]
    centre = arrays["centre"][:n_nodes]
    if (centre < 0).any() or (centre > top).any():
        raise ValueError("array 'centre' holds a rule centre outside the lattice")
    starts, ends = child_start[:n_nodes], child_start[:n_nodes] + child_count[:n_nodes]
    if (child_count[:n_nodes] < 0).any() or (starts < 0).any() or (ends > slots).any():
        raise ValueError("arrays 'child_start'/'child_count' point outside the used child slots")
    if ((alive[:n_nodes] == 0) & (child_count[:n_nodes] == 0)).any():
        raise ValueError("a retired node has no children: the hierarchy has a hole")
    if (child_count[:n_nodes][alive[:n_nodes] == 1] != 0).any():
        raise ValueError("a rule (alive node) also has children")
    used = child_index[:slots]
    if ((used < 0) | (used >= n_nodes)).any():
        raise ValueError("array 'child_index' points outside the nodes")
    if "raw_scores" in arrays and (arrays["raw_scores"][..., 0] < 0).any():
        raise ValueError("array 'raw_scores' holds a negative sample count")


def _model_from_document(cls, document: dict, env: Any, hyper_override: Mapping | None = None):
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
    hyperparameters.update(hyper_override or {})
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
        n_envs = document["training"].get("n_envs", 1)
        if not isinstance(n_envs, int) or isinstance(n_envs, bool) or n_envs < 1:
            raise ValueError(f"training.n_envs must be a positive integer, got {n_envs!r}")
        model.n_envs = n_envs
    try:
        model._setup_model()
    except (TypeError, KeyError) as error:
        raise ValueError(f"the exported hyperparameters do not build a model: {error}") from None
    return model


def load_export(cls, path: str | os.PathLike, env: Any = None, verify_checksum: bool = True):
    """Load ``<path>.json`` + ``<path>.npz`` into a new ``cls`` (HFQL) model, unpickling nothing."""
    json_path, npz_path = _paths(path)
    document = read_document(json_path, verify_checksum=verify_checksum)
    arrays = read_arrays(npz_path, document["arrays"])
    model = _model_from_document(cls, document, env)
    reference = {name: tensor.numpy() for name, tensor in model.policy.state_dict().items()}
    _check_rulebase(arrays, reference)
    model.policy.load_state_dict({name: th.from_numpy(np.array(a)) for name, a in arrays.items()})
    training = document["training"]
    for key, attribute in (("num_timesteps", "num_timesteps"), ("episode_num", "_episode_num")):
        value = training.get(key, 0)
        if not isinstance(value, int) or isinstance(value, bool) or value < 0:
            raise ValueError(f"training.{key} must be a non-negative integer, got {value!r}")
        setattr(model, attribute, value)
    return model


__all__ = [
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "describe_space",
    "export_model",
    "load_export",
    "read_arrays",
    "read_document",
    "space_from_description",
    "spaces_equal",
]
