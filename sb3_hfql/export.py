"""Pickle-free export and import of HFQL models, and hand-written rule bases.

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

Hand-written rule bases
-----------------------
``HFQL.from_rules(env, spec)`` / ``rules_from_spec(spec, env)`` starts learning from rules an
engineer wrote for a uniform grid: a dict, or a YAML/JSON file or string such as::

    membership: triangular          # or crisp (a table); default triangular
    grid: [5, 5]                    # sets per input (optional when every input lists labels)
    inputs:                         # optional: names, and words for the sets
      - name: position
        labels: [FAR-LEFT, LEFT, MIDDLE, RIGHT, FAR-RIGHT]
      - velocity                    # a bare name keeps the automatic words (see sb3_hfql.rules)
    action_names: [left, none, right]   # optional names of Discrete actions
    default: 0                      # optional: the action of every rule not listed
    margin: 1.0                     # how far the chosen action's q starts above the others
    hyperparameters: {max_rules: 40}    # optional HFQL arguments (keyword arguments win)
    rules:                          # later entries override earlier ones
      - if: {velocity: NEGATIVE-LARGE}          # inputs not named match every set
        then: -1
      - if: {position: [LEFT, MIDDLE], velocity: 2}   # a word, an index, a list, or "any"
        then: 1
      - IF position is FAR-RIGHT AND velocity is ZERO THEN 0   # the text form of model.rules()
    table:                          # or: one action per grid node, first input = outer axis
      - [-1, -1, 1, 1, 1]
      - ...

An action is a candidate value (Box; a list for several dimensions; it must be one of the
candidate action centres) or a Discrete action (its index or its name). Each listed rule's q
row starts at ``q_init`` with the chosen action at ``q_init + margin``, so that action is
greedy; rules left out start with equal q (no preference).
"""

from __future__ import annotations

import hashlib
import inspect
import json
import math
import os
import re
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces

FORMAT_NAME = "sb3-hfql-export"
FORMAT_VERSION = 1
_MAX_JSON_BYTES = 64 * 1024 * 1024

# Constructor arguments that describe the run, not the learned model.
_NOT_EXPORTED = {"self", "policy", "env", "tensorboard_log", "verbose", "device", "_init_setup_model"}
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


def _spaces_equal(a: spaces.Space, b: spaces.Space) -> bool:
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


def exportable_parameters() -> list[str]:
    """The HFQL constructor arguments an export records (all but env, logging and device)."""
    from sb3_hfql.hfql import HFQL

    return [name for name in inspect.signature(HFQL.__init__).parameters if name not in _NOT_EXPORTED]


# -- export -----------------------------------------------------------------------------------
def export_model(model: Any, path: str | os.PathLike) -> tuple[Path, Path]:
    """Write ``model`` as ``<path>.json`` and ``<path>.npz``; returns both paths."""
    json_path, npz_path = _paths(path)
    policy = model.policy
    hyperparameters: dict[str, Any] = {}
    notes = []
    for name in exportable_parameters():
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

    from sb3_hfql import __version__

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

    from sb3_hfql.rulebase.geometry import N_CHILD_SLOTS, N_NODES, N_RULES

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
    allowed = set(exportable_parameters())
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
        if not _spaces_equal(model.observation_space, observation_space) or not _spaces_equal(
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


# -- hand-written rule bases --------------------------------------------------------------------
_SPEC_KEYS = {
    "membership",
    "grid",
    "inputs",
    "action_names",
    "default",
    "margin",
    "rules",
    "table",
    "hyperparameters",
}
_TEXT_RULE = re.compile(r"^\s*IF\s+(?P<if>.+?)\s+THEN\s+(?P<then>.+?)\s*$", re.IGNORECASE | re.DOTALL)
_CLAUSE = re.compile(r"^\s*(?P<name>\S+)\s+is\s+(?P<label>\S+)\s*$", re.IGNORECASE)


def load_rule_spec(spec: Any) -> dict:
    """A rule spec as a dict: from a dict, a .yml/.yaml/.json path, or YAML/JSON text."""
    if isinstance(spec, Mapping):
        return dict(spec)
    if isinstance(spec, (str, os.PathLike)):
        text = str(spec)
        if text.endswith((".yml", ".yaml", ".json")):
            path = Path(text)
            if not path.is_file():
                raise FileNotFoundError(f"rule spec file {path} does not exist")
            text = path.read_text(encoding="utf-8")
        import yaml

        try:
            loaded = yaml.safe_load(text)
        except yaml.YAMLError as error:
            raise ValueError(f"the rule spec is not valid YAML/JSON: {error}") from None
        if not isinstance(loaded, Mapping):
            raise ValueError("the rule spec must be a mapping with keys such as grid, inputs and rules")
        return dict(loaded)
    raise ValueError(f"a rule spec must be a dict or a YAML/JSON file or text, got {type(spec).__name__}")


def _spec_inputs(spec: Mapping) -> tuple[list[str | None], list[list[str] | None]]:
    inputs = spec.get("inputs")
    if inputs is None:
        return [], []
    if not isinstance(inputs, list):
        raise ValueError("rule spec 'inputs' must be a list of names or of {name, labels}")
    names: list[str | None] = []
    words: list[list[str] | None] = []
    for k, entry in enumerate(inputs):
        if isinstance(entry, str):
            names.append(entry)
            words.append(None)
        elif isinstance(entry, Mapping):
            extra = set(entry) - {"name", "labels"}
            if extra:
                raise ValueError(f"rule spec inputs[{k}] has unknown keys {sorted(extra)} (use name, labels)")
            labels = entry.get("labels")
            if labels is not None and (
                not isinstance(labels, list) or not labels or not all(isinstance(w, str) for w in labels)
            ):
                raise ValueError(f"rule spec inputs[{k}].labels must be a list of words")
            if labels is not None and len(set(labels)) != len(labels):
                raise ValueError(f"rule spec inputs[{k}].labels repeats a word: {labels}")
            name = entry.get("name")
            if name is not None and not isinstance(name, str):
                raise ValueError(f"rule spec inputs[{k}].name must be a string")
            names.append(name)
            words.append(labels)
        else:
            raise ValueError(f"rule spec inputs[{k}] must be a name or a mapping, got {entry!r}")
    return names, words


def spec_layout(spec: Mapping) -> tuple[str, tuple[int, ...] | None]:
    """The membership and grid a rule spec asks for (grid None: one int per input is unknown yet)."""
    unknown = sorted(set(spec) - _SPEC_KEYS)
    if unknown:
        raise ValueError(f"rule spec has unknown keys {unknown}; known keys are {sorted(_SPEC_KEYS)}")
    membership = spec.get("membership", "triangular")
    if membership not in ("triangular", "crisp"):
        raise ValueError(f"rule spec 'membership' must be 'triangular' or 'crisp', got {membership!r}")
    grid = spec.get("grid")
    _, words = _spec_inputs(spec)
    if grid is None:
        if words and all(w is not None for w in words):
            return membership, tuple(len(w) for w in words)  # type: ignore[arg-type]
        return membership, None
    if isinstance(grid, int) and not isinstance(grid, bool):
        if words:
            return membership, (grid,) * len(words)
        return membership, None if grid is None else (grid,)
    if not isinstance(grid, list) or not all(isinstance(g, int) and not isinstance(g, bool) for g in grid):
        raise ValueError(f"rule spec 'grid' must be an integer or a list of integers, got {grid!r}")
    for k, w in enumerate(words):
        if w is not None and k < len(grid) and len(w) != grid[k]:
            raise ValueError(f"rule spec inputs[{k}] lists {len(w)} labels but grid[{k}] = {grid[k]}")
    return membership, tuple(grid)


def _resolve_action(value: Any, policy, action_names: list[str] | None, where: str) -> int:
    centres = np.asarray(policy.centres_np)
    if policy.discrete:
        names = action_names or []
        if isinstance(value, str):
            text = value.strip()
            if text in names:
                return names.index(text)
            match = re.fullmatch(r"(?:action\s+)?(-?\d+)", text)
            if match is None:
                raise ValueError(f"{where}: unknown action {value!r}; actions are {names or 'their indices'}")
            value = int(match.group(1))
        if isinstance(value, bool) or not isinstance(value, (int, float)) or float(value) != int(value):
            raise ValueError(
                f"{where}: a Discrete action must be an integer or an action name, got {value!r}"
            )
        j = int(value) - int(policy.action_space.start)
        if not 0 <= j < centres.shape[0]:
            raise ValueError(f"{where}: action {value} is outside the action space {policy.action_space}")
        return j
    if isinstance(value, str):
        found = re.findall(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?", value)
        values = [float(v) for v in found]
    elif isinstance(value, (int, float)) and not isinstance(value, bool):
        values = [float(value)]
    elif isinstance(value, list) and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) for v in value
    ):
        values = [float(v) for v in value]
    else:
        raise ValueError(f"{where}: a Box action must be a number or a list of numbers, got {value!r}")
    if len(values) != centres.shape[1]:
        raise ValueError(
            f"{where}: action {value!r} needs {centres.shape[1]} value(s), one per action dimension"
        )
    span = np.maximum(np.asarray(policy.action_space.high) - np.asarray(policy.action_space.low), 1e-12)
    hits = np.flatnonzero((np.abs(centres - np.asarray(values)) <= 1e-6 * span).all(axis=1))
    if hits.size == 0:
        listed = ", ".join(str([float(f"{v:.6g}") for v in row]) for row in centres)
        raise ValueError(
            f"{where}: {values} is not a candidate action; candidates are {listed} "
            f"(set action_centres to include it)"
        )
    return int(hits[0])


def resolve_rule_spec(spec: Any, policy) -> np.ndarray:
    """Per root rule of ``policy``, the candidate index the spec chooses (-1: left free)."""
    from sb3_hfql.rules import default_words

    spec = load_rule_spec(spec)
    membership, grid = spec_layout(spec)
    n_dims = policy.layout.n_dims
    if membership != policy.membership:
        raise ValueError(f"rule spec is {membership} but the model is {policy.membership}")
    if grid is not None and len(grid) == 1 and n_dims > 1 and spec.get("inputs") is None:
        grid = grid * n_dims
    if grid is not None and tuple(grid) != tuple(policy.grid):
        raise ValueError(f"rule spec grid {list(grid)} differs from the model's grid {list(policy.grid)}")
    grid = tuple(policy.grid)
    names, words = _spec_inputs(spec)
    if names and len(names) != n_dims:
        raise ValueError(f"rule spec lists {len(names)} inputs but the observation has {n_dims}")
    names = [n if n is not None else f"x{k}" for k, n in enumerate(names)] or [f"x{k}" for k in range(n_dims)]
    if len(set(names)) != len(names):
        raise ValueError(f"rule spec input names must be distinct, got {names}")
    low, high = np.asarray(policy.obs_low), np.asarray(policy.obs_high)
    words = words or [None] * n_dims
    vocab = [w if w is not None else default_words(grid[k], low[k], high[k]) for k, w in enumerate(words)]
    action_names = spec.get("action_names")
    if action_names is not None and (
        not isinstance(action_names, list) or not all(isinstance(a, str) for a in action_names)
    ):
        raise ValueError("rule spec 'action_names' must be a list of strings")
    if action_names is not None and policy.discrete and len(action_names) != policy.n_actions:
        raise ValueError(
            f"rule spec names {len(action_names)} actions but the action space has {policy.n_actions}"
        )

    def set_indices(k: int, value: Any, where: str) -> list[int]:
        if isinstance(value, list):
            if not value:
                raise ValueError(f"{where}: an empty list of sets for {names[k]!r}")
            return sorted({i for v in value for i in set_indices(k, v, where)})
        if isinstance(value, str):
            if value.lower() in ("any", "*"):
                return list(range(grid[k]))
            if vocab[k] is not None and value in vocab[k]:
                return [list(vocab[k]).index(value)]
            if re.fullmatch(r"\d+", value):
                value = int(value)
            else:
                known = list(vocab[k]) if vocab[k] is not None else f"indices 0..{grid[k] - 1}"
                raise ValueError(f"{where}: {value!r} is not a set of {names[k]!r}; its sets are {known}")
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{where}: a set must be a word, an index or a list, got {value!r}")
        if not 0 <= value < grid[k]:
            raise ValueError(f"{where}: set index {value} of {names[k]!r} is outside 0..{grid[k] - 1}")
        return [value]

    shape = grid
    chosen = np.full(shape, -1, dtype=np.int64)
    if "default" in spec:
        chosen[...] = _resolve_action(spec["default"], policy, action_names, "rule spec 'default'")
    table = spec.get("table")
    if table is not None:
        try:
            cells = np.empty(shape, dtype=object)
            flat = np.array(table, dtype=object)
            ok = flat.shape[: len(shape)] == shape
        except ValueError:
            ok = False
        expected_depth = len(shape) + (0 if policy.discrete or policy.centres_np.shape[1] == 1 else 1)
        if not ok or flat.ndim != expected_depth:
            raise ValueError(
                f"rule spec 'table' must be nested lists of shape {list(shape)} (one action per rule)"
            )
        for index in np.ndindex(*shape):
            cell = flat[index]
            cell = cell.tolist() if isinstance(cell, np.ndarray) else cell
            cells[index] = _resolve_action(cell, policy, action_names, f"rule spec table{list(index)}")
        chosen[...] = cells.astype(np.int64)
    rules = spec.get("rules") or []
    if not isinstance(rules, list):
        raise ValueError("rule spec 'rules' must be a list")
    for n, rule in enumerate(rules):
        where = f"rule spec rules[{n}]"
        if isinstance(rule, str):
            match = _TEXT_RULE.match(rule)
            if match is None:
                raise ValueError(f"{where}: write 'IF <input> is <set> AND ... THEN <action>', got {rule!r}")
            condition: dict[str, Any] = {}
            for clause in re.split(r"\s+AND\s+", match.group("if"), flags=re.IGNORECASE):
                found = _CLAUSE.match(clause)
                if found is None:
                    raise ValueError(
                        f"{where}: cannot read the condition {clause!r} (write '<input> is <set>')"
                    )
                condition[found.group("name")] = found.group("label")
            then: Any = match.group("then")
        elif isinstance(rule, Mapping):
            extra = set(rule) - {"if", "then"}
            if extra or "then" not in rule:
                raise ValueError(f"{where} must have the keys 'if' and 'then' (got {sorted(rule)})")
            condition = rule.get("if") or {}
            if not isinstance(condition, Mapping):
                raise ValueError(f"{where}: 'if' must map input names to sets")
            then = rule["then"]
        else:
            raise ValueError(f"{where} must be a mapping with 'if'/'then' or an 'IF ... THEN ...' string")
        axes: list[list[int]] = [list(range(grid[k])) for k in range(n_dims)]
        for key, value in condition.items():
            if isinstance(key, int) and not isinstance(key, bool) and 0 <= key < n_dims:
                k = key
            elif key in names:
                k = names.index(key)
            else:
                raise ValueError(f"{where}: {key!r} is not an input; inputs are {names}")
            axes[k] = set_indices(k, value, where)
        j = _resolve_action(then, policy, action_names, where)
        chosen[np.ix_(*axes)] = j
    return chosen.reshape(-1)


def rules_from_spec(spec: Any, env: Any, cls=None, **kwargs: Any):
    """A new HFQL model on ``env`` whose initial q makes the spec's actions greedy.

    :param spec: a dict, a .yml/.yaml/.json path or YAML text (see the module docstring)
    :param env: the environment (a Gymnasium env, a VecEnv or an id)
    :param kwargs: further HFQL arguments (they win over the spec's ``hyperparameters``)
    """
    if cls is None:
        from sb3_hfql.hfql import HFQL as cls  # noqa: N813
    spec = load_rule_spec(spec)
    membership, grid = spec_layout(spec)
    params = dict(spec.get("hyperparameters") or {})
    if not isinstance(spec.get("hyperparameters") or {}, Mapping):
        raise ValueError("rule spec 'hyperparameters' must be a mapping of HFQL arguments")
    params.update(kwargs)
    for key, value in (("membership", membership), ("grid", grid)):
        if (
            key in params
            and value is not None
            and params[key] != value
            and tuple(np.atleast_1d(params[key])) != value
        ):
            raise ValueError(f"{key}={params[key]!r} conflicts with the rule spec's {key} {value!r}")
    params["membership"] = membership
    if grid is not None:
        params["grid"] = grid[0] if len(grid) == 1 else grid
    elif "grid" not in params:
        raise ValueError("rule spec needs a 'grid' (sets per input) or inputs that all list their labels")
    params.pop("variant", None)
    margin = spec.get("margin", 1.0)
    if (
        isinstance(margin, bool)
        or not isinstance(margin, (int, float))
        or not margin > 0
        or not math.isfinite(margin)
    ):
        raise ValueError(f"rule spec 'margin' must be a positive number, got {margin!r}")
    model = cls("FuzzyPolicy", env, **params)
    chosen = resolve_rule_spec(spec, model.policy)
    apply_root_actions(model, chosen, float(margin))
    return model


def apply_root_actions(model: Any, chosen: np.ndarray, margin: float = 1.0) -> None:
    """Make candidate ``chosen[i]`` greedy in root rule i (skip -1) of a fresh (unsplit) model."""
    policy = model.policy
    n_roots = policy.layout.n_roots
    if policy.n_rules != n_roots or not np.all(policy.alive.numpy()[:n_roots] == 1):
        raise ValueError("rules can only be written into a fresh rule base (before any rule was split)")
    chosen = np.asarray(chosen, dtype=np.int64).reshape(-1)
    if chosen.shape[0] != n_roots:
        raise ValueError(f"expected {n_roots} root actions, got {chosen.shape[0]}")
    q = policy.q.numpy()
    base = float(policy.q_init)
    for i in np.flatnonzero(chosen >= 0):
        q[i, :] = base
        q[i, chosen[i]] = base + margin


__all__ = [
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "apply_root_actions",
    "describe_space",
    "export_model",
    "exportable_parameters",
    "load_export",
    "load_rule_spec",
    "read_arrays",
    "read_document",
    "resolve_rule_spec",
    "rules_from_spec",
    "space_from_description",
]
