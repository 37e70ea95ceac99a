"""Hardening: what a user sees for bad input, and what survives an interrupted run or save.

``test_bad_input`` is one table of case -> exception and message. Cases that
``tests/test_hfql.py`` already checks are not repeated here:

- NaN/inf observations during learn (``test_non_finite_observation_during_learn``), NaN/inf
  rewards (``test_non_finite_reward``), NaN/inf and a (3,) shape to predict on a Discrete-action
  model and a Gym ``(obs, info)`` tuple (``test_predict_errors``);
- Dict, (36, 36, 3) image, (3, 4) Box and Tuple-with-a-Box observation spaces
  (``test_unsupported_observation_space``); MultiDiscrete, MultiBinary, 2-D Box and Dict action
  spaces (``test_unsupported_action_space``); unbounded observations
  (``test_unbounded_observation_needs_bounds``);
- random bytes, a zip without a model and a DQN file (``test_load_not_an_hfql_model``); a model
  loaded with CartPole or a Discrete-action env (``test_load_with_mismatched_env``).

Every case must raise our message (or SB3's, for SB3's own checks): the exception is never
raised from inside numba or torch.
"""

from __future__ import annotations

import hashlib
import os
import re
import struct
import zipfile
from pathlib import Path
from types import SimpleNamespace

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from conftest import BadValueEnv, OneStepEnv, Point2DEnv, SpacesEnv
from gymnasium import spaces
from stable_baselines3 import A2C
from stable_baselines3.common import save_util
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import DummyVecEnv

from sb3_hfql import HFQL
from sb3_hfql.angles import DETECT_STEPS

BOX2 = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
CAR_SPACE = gym.make("MountainCar-v0").observation_space


# -- tiny envs --------------------------------------------------------------------------------------
class TerminalNaNEnv(OneStepEnv):
    """OneStepEnv whose terminal observation (the one SB3 hides in info) is NaN."""

    def step(self, action):
        return np.array([np.nan], dtype=np.float32), 1.0, True, False, {}


class ScaledPointEnv(Point2DEnv):
    """Point2DEnv observed at 3x its position: mostly outside the declared [-1, 1] box."""

    clip = False

    def _view(self, pos):
        view = 3.0 * pos
        return (np.clip(view, -1.0, 1.0) if self.clip else view).astype(np.float32)

    def reset(self, *, seed=None, options=None):
        obs, info = super().reset(seed=seed, options=options)
        return self._view(self.pos), info

    def step(self, action):
        _, reward, terminated, truncated, info = super().step(action)
        return self._view(self.pos), reward, terminated, truncated, info


class ClippedPointEnv(ScaledPointEnv):
    """ScaledPointEnv with its observations clipped onto the box's edge."""

    clip = True


class FlakyEnv(Point2DEnv):
    """Point2DEnv that raises once, at its ``fail_at``-th step overall."""

    def __init__(self, fail_at: int):
        super().__init__()
        self.fail_at, self.calls = fail_at, 0

    def step(self, action):
        self.calls += 1
        if self.calls == self.fail_at:
            raise RuntimeError("sensor failure")
        return super().step(action)


class RaiseAt(BaseCallback):
    def __init__(self, at: int, error: BaseException):
        super().__init__()
        self.at, self.error = at, error

    def _on_step(self) -> bool:
        if self.n_calls == self.at:
            raise self.error
        return True


# -- helpers --------------------------------------------------------------------------------------
def state_hash(model: HFQL) -> str:
    digest = hashlib.sha256()
    for name, tensor in sorted(model.policy.state_dict().items()):
        digest.update(name.encode())
        digest.update(tensor.numpy().tobytes())
    return digest.hexdigest()


def assert_same_state(a: HFQL, b: HFQL) -> None:
    for name, tensor in a.policy.state_dict().items():
        assert th.equal(tensor, b.policy.state_dict()[name]), name


def uniform_obs(model: HFQL, n: int, scale: float = 1.0, seed: int = 0) -> np.ndarray:
    low, high = model.policy.obs_low.numpy(), model.policy.obs_high.numpy()
    mid, half = (low + high) / 2, (high - low) / 2
    rng = np.random.default_rng(seed)
    return (mid + scale * half * rng.uniform(-1, 1, size=(n, low.shape[0]))).astype(np.float32)


def member_data_offset(path: Path, member: str) -> tuple[int, int]:
    """(offset, size) of a stored zip member's bytes."""
    with zipfile.ZipFile(path) as archive:
        info = archive.getinfo(member)
    with open(path, "rb") as file:
        file.seek(info.header_offset + 26)
        name_length, extra_length = struct.unpack("<HH", file.read(4))
    return info.header_offset + 30 + name_length + extra_length, info.compress_size


def rewrite_zip(source: Path, target: Path, replace: dict[str, bytes | None]) -> Path:
    """Copy a zip, replacing members (None drops them)."""
    with zipfile.ZipFile(source) as zin, zipfile.ZipFile(target, "w") as zout:
        for info in zin.infolist():
            content = replace.get(info.filename, zin.read(info.filename))
            if content is not None:
                zout.writestr(info, content)
    return target


@pytest.fixture(scope="module")
def kit(tmp_path_factory):
    """Trained models and a saved file shared by the table's cases (read-only)."""
    root = tmp_path_factory.mktemp("kit")
    car = HFQL("MountainCar-v0", max_rules=10, seed=0).learn(600)
    car.save(root / "car.zip")
    return SimpleNamespace(
        root=root,
        car=car,
        car_path=root / "car.zip",
        box=HFQL("MountainCarContinuous-v0", seed=0).learn(300),
        point=HFQL(Point2DEnv(), seed=0),
    )


# -- the bad-input matrix ---------------------------------------------------------------------------
def _truncated(kit, n_bytes):
    """Load the first n_bytes (negative: all but the last -n_bytes) of a good file."""
    raw = kit.car_path.read_bytes()
    path = kit.root / f"truncated_{n_bytes}.zip"
    path.write_bytes(raw[: n_bytes if n_bytes >= 0 else len(raw) + n_bytes])
    return HFQL.load(path)


def _half_truncated(kit):
    raw = kit.car_path.read_bytes()
    path = kit.root / "truncated_half.zip"
    path.write_bytes(raw[: len(raw) // 2])
    return HFQL.load(path)


def _bit_flip(kit, member):
    offset, size = member_data_offset(kit.car_path, member)
    raw = bytearray(kit.car_path.read_bytes())
    raw[offset + size // 2] ^= 0xFF
    path = kit.root / f"flipped_{member}.zip"
    path.write_bytes(bytes(raw))
    return HFQL.load(path)


def _other_rule_base(kit):
    other = kit.root / "grid3.zip"
    HFQL("MountainCar-v0", grid=3).save(other)
    with zipfile.ZipFile(other) as archive:
        policy = archive.read("policy.pth")
    return HFQL.load(rewrite_zip(kit.car_path, kit.root / "mixed.zip", {"policy.pth": policy}))


def _a2c_file(kit):
    A2C("MlpPolicy", "CartPole-v1").save(kit.root / "a2c.zip")
    return HFQL.load(kit.root / "a2c.zip")


def _vec(*envs):
    return DummyVecEnv([lambda env=env: env for env in envs])


NOT_OURS = ("/numba/", "/torch/")

CASES = [
    # non-finite values the env produces (one env of two; terminal observations; -inf reward)
    (
        "nan-reset-obs-second-env",
        lambda k: HFQL(_vec(BadValueEnv(100), BadValueEnv(0))).learn(50),
        ValueError,
        r"non-finite observation \(NaN or infinity\) at index 1: \[nan, nan\]",
    ),
    (
        "inf-step-obs-second-env",
        lambda k: HFQL(_vec(BadValueEnv(100), BadValueEnv(3, np.inf))).learn(50),
        ValueError,
        r"non-finite observation returned by env\.step\(\) \(NaN or infinity\) at index 1",
    ),
    (
        "nan-terminal-observation",
        lambda k: HFQL(TerminalNaNEnv(), observation_bounds=(0, 1)).learn(5),
        ValueError,
        r"non-finite observation returned by env\.step\(\).*VecCheckNan",
    ),
    (
        "minus-inf-reward",
        lambda k: HFQL(BadValueEnv(3, -np.inf, in_reward=True)).learn(50),
        ValueError,
        r"non-finite reward \[-inf\] from the environment",
    ),
    (
        "nan-learning-rate",
        lambda k: HFQL(Point2DEnv(), learning_rate=float("nan")).learn(10),
        ValueError,
        r"learning_rate must be a finite number in \[0, 1\], got nan",
    ),
    (
        "inf-learning-rate-schedule",
        lambda k: HFQL(Point2DEnv(), learning_rate=lambda p: np.inf).learn(10),
        ValueError,
        r"the learning_rate schedule returned an invalid value: learning_rate must be a finite number in \[0, 1\], got inf",
    ),
    # predict: non-finite values, dtypes, shapes
    (
        "predict-nan-box-action",
        lambda k: k.box.predict(np.array([np.nan, 0.0])),
        ValueError,
        r"non-finite observation \(NaN or infinity\) at index 0",
    ),
    (
        "predict-inf-third-row",
        lambda k: k.point.predict(np.array([[0, 0], [0, 0], [np.inf, 0]])),
        ValueError,
        r"non-finite observation \(NaN or infinity\) at index 2: \[inf, 0\.0\]",
    ),
    (
        "predict-str",
        lambda k: k.car.predict(np.array(["0.1", "0.0"])),
        ValueError,
        r"observations must be real numbers .* dtype <U3",
    ),
    (
        "predict-object",
        lambda k: k.car.predict(np.array([None, 0.0], dtype=object)),
        ValueError,
        r"observations must be real numbers .* dtype object",
    ),
    (
        "predict-complex",
        lambda k: k.car.predict(np.array([0.1 + 1j, 0.0])),
        ValueError,
        r"observations must be real numbers .* dtype complex128",
    ),
    (
        "predict-dict",
        lambda k: k.car.predict({"obs": np.zeros(2)}),
        ValueError,
        r"predict\(\) got a dict \(keys \['obs'\]\)",
    ),
    (
        "predict-ragged-list",
        lambda k: k.car.predict([[0.0, 0.0], [0.0]]),
        ValueError,
        r"could not read the observation as an array",
    ),
    (
        "predict-scalar",
        lambda k: k.car.predict(0.5),
        ValueError,
        r"Unexpected observation shape \(\) for Box environment, please use \(2,\)",
    ),
    (
        "predict-column",
        lambda k: k.car.predict(np.zeros((2, 1))),
        ValueError,
        r"Unexpected observation shape \(2, 1\)",
    ),
    (
        "predict-3d",
        lambda k: k.car.predict(np.zeros((4, 3, 2))),
        ValueError,
        r"Unexpected observation shape \(4, 3, 2\)",
    ),
    (
        "predict-wrong-width-box-action",
        lambda k: k.box.predict(np.zeros((5, 3))),
        ValueError,
        r"Unexpected observation shape \(5, 3\)",
    ),
    # spaces
    (
        "tuple-of-discrete-and-box-observation",
        lambda k: HFQL(SpacesEnv(spaces.Tuple((spaces.Discrete(2), BOX2)), spaces.Discrete(2))),
        ValueError,
        r"needs a 1-D Box observation space .* or a tabular one .* got Tuple\(Discrete\(2\), Box",
    ),
    (
        "tuple-observation",
        lambda k: HFQL(SpacesEnv(spaces.Tuple((BOX2, BOX2)), spaces.Discrete(2))),
        ValueError,
        r"needs a 1-D Box observation space .* got Tuple.*FlattenObservation",
    ),
    (
        "dict-observation-box-action",
        lambda k: HFQL(SpacesEnv(spaces.Dict({"a": BOX2}), BOX2)),
        ValueError,
        r"needs a 1-D Box observation space .* got Dict",
    ),
    (
        "channel-first-image",
        lambda k: HFQL(SpacesEnv(spaces.Box(0, 255, (3, 32, 32), np.uint8), BOX2)),
        ValueError,
        r"needs a 1-D Box observation space .* got Box\(0, 255, \(3, 32, 32\), uint8\)",
    ),
    (
        "multibinary-observation-and-action",
        lambda k: HFQL(SpacesEnv(spaces.MultiBinary(2), spaces.MultiBinary(2))),
        ValueError,
        r"supports Discrete and 1-D Box action spaces, got MultiBinary\(2\)",
    ),
    (
        "multidiscrete-3-action",
        lambda k: HFQL(SpacesEnv(BOX2, spaces.MultiDiscrete([3, 3, 3]))),
        ValueError,
        r"supports Discrete and 1-D Box action spaces, got MultiDiscrete\(\[3 3 3\]\)",
    ),
    (
        "unbounded-box-action",
        lambda k: HFQL(SpacesEnv(BOX2, spaces.Box(-np.inf, np.inf, (1,)))),
        AssertionError,
        r"Continuous action space must have a finite lower and upper bound",
    ),
    # bounds
    (
        "zero-width-space",
        lambda k: HFQL(SpacesEnv(spaces.Box(np.float32([0, 1]), np.float32([1, 1])), spaces.Discrete(2))),
        ValueError,
        r"the observation space has zero or negative width on dimension\(s\) \[1\] \(low=\[1\.0\], high=\[1\.0\]\)",
    ),
    (
        "zero-width-bounds",
        lambda k: HFQL(Point2DEnv(), observation_bounds=([-1, 0.5], [1, 0.5])),
        ValueError,
        r"observation_bounds has zero or negative width on dimension\(s\) \[1\]",
    ),
    (
        "inverted-bounds",
        lambda k: HFQL(Point2DEnv(), observation_bounds=(1, -1)),
        ValueError,
        r"observation_bounds has zero or negative width on dimension\(s\) \[0, 1\]",
    ),
    (
        "nan-bounds",
        lambda k: HFQL(Point2DEnv(), observation_bounds=([np.nan, -1], [1, 1])),
        ValueError,
        r"observation_bounds low\[0\] must be a number, got nan",
    ),
    (
        "bounds-wrong-length",
        lambda k: HFQL(Point2DEnv(), observation_bounds=([0, 0, 0], [1, 1, 1])),
        ValueError,
        r"observation_bounds must be a pair \(low, high\) of scalars or length-2 sequences",
    ),
    (
        "unknown-trace-kind",
        lambda k: HFQL(Point2DEnv(), trace_lambda=0.9, trace_kind="dutch"),
        ValueError,
        r"trace_kind must be one of \['accumulating', 'replacing'\], got 'dutch'",
    ),
    (
        "max-rules-not-whole",
        lambda k: HFQL(Point2DEnv(), grid=2, max_rules=4.5),
        ValueError,
        r"max_rules must be a whole number >= 0 \(the rule budget; None keeps a uniform grid\), got 4.5 \(float\)",
    ),
    # rule budget
    (
        "max-rules-below-grid",
        lambda k: HFQL(Point2DEnv(), grid=3, max_rules=5),
        ValueError,
        r"max_rules=5 is smaller than the initial grid \(3, 3\) of 9 rules",
    ),
    (
        "max-rules-below-mixed-grid",
        lambda k: HFQL(Point2DEnv(), membership="crisp", grid=(2, 4), max_rules=7),
        ValueError,
        r"max_rules=7 is smaller than the initial grid \(2, 4\) of 8 rules",
    ),
    (
        "max-rules-zero",
        lambda k: HFQL(Point2DEnv(), variant="HFQL", max_rules=0),
        ValueError,
        r"max_rules=0 is smaller than the initial grid \(2, 2\) of 4 rules",
    ),
    # every constructor argument, with the exact message (issue 13's list)
    *[
        (
            name,
            lambda k, kwargs=kwargs: HFQL(Point2DEnv(), **kwargs),
            ValueError,
            "^" + re.escape(message) + "$",
        )
        for name, kwargs, message in [
            (
                "grid-2.5",
                {"grid": 2.5},
                "grid must be a whole number >= 2 (sets per input) or a list of one per input, got 2.5 (float)",
            ),
            (
                "grid-str",
                {"grid": "7"},
                "grid must be a whole number >= 2 (sets per input) or a list of one per input, got '7' (str)",
            ),
            (
                "splits-per-episode-2.5",
                {"splits_per_episode": 2.5},
                "splits_per_episode must be a whole number >= 0, got 2.5 (float)",
            ),
            (
                "min-samples-nan",
                {"min_samples": float("nan")},
                "min_samples must be a whole number >= 0, got nan (float)",
            ),
            (
                "exploration-fraction-negative",
                {"exploration_fraction": -0.1},
                "exploration_fraction must be in [0, 1], got -0.1",
            ),
            (
                "observation-bounds-1e308",
                {"observation_bounds": (-1e308, 1e308)},
                "observation_bounds on dimension(s) [0, 1] spans a width that does not fit in a float "
                "(low=[-1e+308, -1e+308], high=[1e+308, 1e+308]); give the range the inputs really take",
            ),
            ("gamma-str", {"gamma": "0.9"}, "gamma must be a number in [0, 1), got '0.9' (str)"),
            ("gamma-list", {"gamma": [1]}, "gamma must be a number in [0, 1), got [1] (list)"),
            (
                "action-centres-2.5",
                {"action_centres": 2.5},
                "action_centres must be a count >= 2, or one count or list of values per action dimension, "
                "got 2.5 (float)",
            ),
            (
                "action-centres-nan",
                {"action_centres": ((float("nan"), 1.0), (0.0, 1.0))},
                "action_centres[0][0] must be a finite number, got nan",
            ),
            (
                "learning-rate-str",
                {"learning_rate": "0.1"},
                "learning_rate must be a number in [0, 1], got '0.1' (str)",
            ),
            (
                "max-rules-inf",
                {"max_rules": float("inf")},
                "max_rules must be a whole number >= 0 (the rule budget; None keeps a uniform grid), got inf (float)",
            ),
            (
                "max-rules-nan",
                {"max_rules": float("nan")},
                "max_rules must be a whole number >= 0 (the rule budget; None keeps a uniform grid), got nan (float)",
            ),
            (
                "max-rules-1e12",
                {"max_rules": 10**12},
                "the rule base would need 2.8 PiB for its arrays (grid=2 over 2 inputs: 4 initial rules, "
                "max_rules=1,000,000,000,000, 9 candidate actions), above the limit of 2.0 GiB; lower grid or "
                "max_rules (a hierarchical rule base grows from a coarse grid), use fewer action_centres, or "
                "raise the limit with the environment variable SB3_HFQL_MEMORY_LIMIT (bytes)",
            ),
            ("seed-negative", {"seed": -1}, "seed must be a whole number in [0, 4294967295], got -1"),
            (
                "seed-2**64",
                {"seed": 2**64},
                "seed must be a whole number in [0, 4294967295], got 18446744073709551616",
            ),
        ]
    ],
    # model files
    (
        "empty-file",
        lambda k: _truncated(k, 0),
        ValueError,
        r"truncated_0\.zip.*is not an HFQL model: it could not be read as a Stable-Baselines3 zip",
    ),
    (
        "truncated-header",
        lambda k: _truncated(k, 100),
        ValueError,
        r"truncated_100\.zip.*is not an HFQL model: it could not be read",
    ),
    (
        "truncated-half",
        _half_truncated,
        ValueError,
        r"truncated_half\.zip.*is not an HFQL model: it holds no model data.*truncated or corrupted",
    ),
    (
        "truncated-tail",
        lambda k: _truncated(k, -10),
        ValueError,
        r"truncated_-10\.zip.*is not an HFQL model: it could not be read",
    ),
    (
        "bit-flip-in-q-table",
        lambda k: _bit_flip(k, "policy.pth"),
        ValueError,
        r"flipped_policy\.pth\.zip.*is not an HFQL model: it could not be read",
    ),
    (
        "bit-flip-in-data",
        lambda k: _bit_flip(k, "data"),
        ValueError,
        r"flipped_data\.zip.*is not an HFQL model: it could not be read",
    ),
    (
        "garbage-policy-pth",
        lambda k: HFQL.load(rewrite_zip(k.car_path, k.root / "g.zip", {"policy.pth": b"junk"})),
        ValueError,
        r"g\.zip.*is not an HFQL model: it could not be read",
    ),
    (
        "garbage-data-json",
        lambda k: HFQL.load(rewrite_zip(k.car_path, k.root / "j.zip", {"data": b"{nope"})),
        ValueError,
        r"j\.zip.*is not an HFQL model: it could not be read",
    ),
    (
        "missing-policy-pth",
        lambda k: HFQL.load(rewrite_zip(k.car_path, k.root / "m.zip", {"policy.pth": None})),
        ValueError,
        r"m\.zip.*is a corrupted HFQL model: it holds no policy parameters",
    ),
    (
        "policy-of-another-rule-base",
        _other_rule_base,
        ValueError,
        r"mixed\.zip.*is a corrupted HFQL model: its saved rule base does not fit its saved settings: "
        r"array 'centre' breaks 'shape \(44, 2\) \(what the hyperparameters describe\)': it has shape \(9, 2\)",
    ),
    (
        "folder-instead-of-file",
        lambda k: HFQL.load(k.root),
        ValueError,
        r"is not an HFQL model: it could not be read .*Is a directory",
    ),
    ("a2c-file", _a2c_file, ValueError, r"a2c\.zip.*is not an HFQL model: its policy is ActorCriticPolicy"),
    # a saved model loaded with an env whose spaces differ
    (
        "load-other-bounds",
        lambda k: HFQL.load(k.car_path, env=SpacesEnv(BOX2, spaces.Discrete(3))),
        ValueError,
        r"Observation spaces do not match",
    ),
    (
        "load-other-obs-dtype",
        lambda k: HFQL.load(
            k.car_path,
            env=SpacesEnv(
                spaces.Box(
                    CAR_SPACE.low.astype(np.float64), CAR_SPACE.high.astype(np.float64), dtype=np.float64
                ),
                spaces.Discrete(3),
            ),
        ),
        ValueError,
        r"Observation spaces do not match: .*float32\) != .*float64\)",
    ),
    (
        "load-fewer-actions",
        lambda k: HFQL.load(k.car_path, env=SpacesEnv(CAR_SPACE, spaces.Discrete(2))),
        ValueError,
        r"Action spaces do not match: Discrete\(3\) != Discrete\(2\)",
    ),
    (
        "load-other-obs-width",
        lambda k: HFQL.load(k.car_path, env=SpacesEnv(spaces.Box(-1, 1, (3,)), spaces.Discrete(3))),
        ValueError,
        r"Observation spaces do not match",
    ),
]


def _case(entry):
    if hasattr(entry, "marks"):  # already a pytest.param
        return pytest.param(*entry.values, marks=entry.marks, id=entry.values[0])
    return pytest.param(*entry, id=entry[0])


@pytest.mark.parametrize("name,action,error,match", [_case(c) for c in CASES])
def test_bad_input(kit, name, action, error, match):
    with pytest.raises(error, match=match) as info:
        action(kit)
    # our (or SB3's) message comes first: the exception is not raised inside numba or torch
    origin = info.traceback[-1].path
    assert not any(part in str(origin) for part in NOT_OURS), f"{name} raised from {origin}"


# -- observations outside the bounds: clipped onto the edge -------------------------------------------
@pytest.mark.parametrize(
    "make",
    [
        lambda: HFQL("MountainCar-v0", membership="crisp", seed=0),
        lambda: HFQL("MountainCar-v0", variant="HFQL", max_rules=16, min_samples=5, seed=0),
        lambda: HFQL(Point2DEnv(), seed=0),
    ],
    ids=["crisp-discrete", "hierarchical-discrete", "triangular-box"],
)
def test_outside_bounds_predicts_the_clipped_points_action(make):
    model = make().learn(3000)
    obs = uniform_obs(model, 400, scale=3.0)
    low, high = model.policy.obs_low.numpy(), model.policy.obs_high.numpy()
    assert ((obs < low) | (obs > high)).any(axis=1).mean() > 0.5
    clipped = np.clip(obs, low, high).astype(np.float32)
    actions, _ = model.predict(obs, deterministic=True)
    np.testing.assert_array_equal(actions, model.predict(clipped, deterministic=True)[0])
    far = np.array([[1e30, -1e30]], dtype=np.float32)
    np.testing.assert_array_equal(
        model.predict(far, deterministic=True)[0],
        model.predict(np.clip(far, low, high).astype(np.float32), deterministic=True)[0],
    )


@pytest.mark.parametrize(
    "kwargs", [{}, {"variant": "HFQL", "max_rules": 12, "min_samples": 5}], ids=["FQL", "HFQL"]
)
def test_outside_bounds_learns_as_the_clipped_env(kwargs):
    """An env observed outside its declared box learns what the env clipped onto the box learns."""
    outside = HFQL(ScaledPointEnv(), seed=4, **kwargs).learn(2000)
    clipped = HFQL(ClippedPointEnv(), seed=4, **kwargs).learn(2000)
    assert outside.n_rules == clipped.n_rules
    if kwargs:
        assert outside.n_rules > 4
    for name, tensor in outside.policy.state_dict().items():
        np.testing.assert_allclose(tensor.numpy(), clipped.policy.state_dict()[name].numpy(), err_msg=name)


# -- faults: interrupted training ---------------------------------------------------------------------
def _assert_usable(model: HFQL, tmp_path: Path, steps_done: int) -> None:
    assert model.num_timesteps == steps_done
    assert th.isfinite(model.policy.q).all()
    obs = uniform_obs(model, 50)
    actions, _ = model.predict(obs, deterministic=True)
    assert actions.shape == (50, 2)
    model.save(tmp_path / "after_fault.zip")
    loaded = HFQL.load(tmp_path / "after_fault.zip")
    assert_same_state(model, loaded)
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], actions)
    before = model.policy.q.clone()
    model.learn(400, reset_num_timesteps=False)
    n_envs = model.n_envs
    assert model.num_timesteps == steps_done + -(-400 // n_envs) * n_envs
    assert not th.equal(model.policy.q, before)


@pytest.mark.parametrize(
    "kwargs", [{}, {"variant": "HFQL", "max_rules": 12, "min_samples": 3}], ids=["FQL", "HFQL"]
)
def test_env_exception_leaves_model_usable(tmp_path, kwargs):
    env = FlakyEnv(fail_at=250)
    model = HFQL(env, seed=0, **kwargs)
    looked = env.calls  # angle_inputs="detect" stepped it to look at its two inputs bounded to [-1, 1]
    assert looked == DETECT_STEPS
    with pytest.raises(RuntimeError, match="sensor failure"):
        model.learn(1000)
    _assert_usable(model, tmp_path, 249 - looked)


@pytest.mark.parametrize(
    "error", [RuntimeError("callback bug"), KeyboardInterrupt()], ids=["error", "ctrl-c"]
)
@pytest.mark.parametrize("n_envs", [1, 3])
def test_callback_exception_leaves_model_usable(tmp_path, error, n_envs):
    model = HFQL(make_vec_env(Point2DEnv, n_envs=n_envs, seed=0), variant="HFQL", max_rules=12, seed=0)
    with pytest.raises(type(error)):
        model.learn(3000, callback=RaiseAt(100, error))
    _assert_usable(model, tmp_path, 100 * n_envs)


def test_checkpoints_of_an_interrupted_run_load_and_resume(tmp_path):
    kwargs = dict(variant="HFQL", max_rules=100, min_samples=3, expansion_policy="td_error", seed=0)
    clean, crashed = tmp_path / "clean", tmp_path / "crashed"
    # the same run, uninterrupted (the same total: the exploration schedule depends on it)
    HFQL(FlakyEnv(fail_at=10**9), **kwargs).learn(1000, callback=CheckpointCallback(100, str(clean), "hfql"))
    model = HFQL(FlakyEnv(fail_at=350), **kwargs)
    with pytest.raises(RuntimeError, match="sensor failure"):
        model.learn(1000, callback=CheckpointCallback(100, str(crashed), "hfql"))
    names = sorted(p.name for p in crashed.iterdir())
    assert names == ["hfql_100_steps.zip", "hfql_200_steps.zip", "hfql_300_steps.zip"]  # no partial files
    # the checkpoints before the crash are the uninterrupted run's
    for name in names:
        assert_same_state(HFQL.load(clean / name), HFQL.load(crashed / name))

    resumed = HFQL.load(crashed / "hfql_300_steps.zip", env=Point2DEnv())
    assert resumed.num_timesteps == 300 and resumed.n_rules > 4
    rules_before, q_before = resumed.n_rules, resumed.policy.q.clone()
    resumed.learn(700, reset_num_timesteps=False, callback=CheckpointCallback(350, str(crashed), "resumed"))
    assert resumed.num_timesteps == 1000
    assert rules_before < resumed.n_rules <= 100  # the rule base goes on growing
    assert not th.equal(resumed.policy.q, q_before)
    assert (crashed / "resumed_1000_steps.zip").exists()
    assert HFQL.load(crashed / "resumed_1000_steps.zip").num_timesteps == 1000


# -- faults: interrupted save -----------------------------------------------------------------------
def _failing_torch_save(real_save, error):
    """th.save that writes half of what it would, then raises."""

    def save(obj, file, *args, **kwargs):
        import io

        buffer = io.BytesIO()
        real_save(obj, buffer, *args, **kwargs)
        file.write(buffer.getvalue()[: len(buffer.getvalue()) // 2])
        raise error

    return save


@pytest.mark.parametrize(
    "error", [OSError(28, "No space left on device"), KeyboardInterrupt()], ids=["disk-full", "ctrl-c"]
)
@pytest.mark.parametrize("suffix", [".zip", ""], ids=["model.zip", "model"])
def test_interrupted_save_keeps_the_previous_file(tmp_path, monkeypatch, error, suffix):
    old = HFQL(OneStepEnv(), observation_bounds=(0, 1), grid=2, seed=0).learn(10)
    path = tmp_path / f"model{suffix}"
    old.save(path)
    on_disk = tmp_path / "model.zip"
    good_bytes = on_disk.read_bytes()

    new = HFQL(OneStepEnv(), observation_bounds=(0, 1), grid=2, seed=1, q_init=5.0).learn(20)
    monkeypatch.setattr(save_util.th, "save", _failing_torch_save(th.save, error))
    with pytest.raises(type(error)):
        new.save(path)
    monkeypatch.undo()

    assert sorted(os.listdir(tmp_path)) == ["model.zip"]  # no partial or temporary file remains
    assert on_disk.read_bytes() == good_bytes
    assert_same_state(HFQL.load(path), old)


def test_interrupted_first_save_leaves_no_file(tmp_path, monkeypatch):
    model = HFQL(OneStepEnv(), observation_bounds=(0, 1), grid=2)

    def broken_writestr(self, name, *args, **kwargs):
        raise OSError(5, "Input/output error")

    monkeypatch.setattr(zipfile.ZipFile, "writestr", broken_writestr)
    with pytest.raises(OSError, match="Input/output error"):
        model.save(tmp_path / "sub" / "model.zip")
    monkeypatch.undo()
    assert os.listdir(tmp_path / "sub") == []
    with pytest.raises(FileNotFoundError):
        HFQL.load(tmp_path / "sub" / "model.zip")


def test_atomic_save_keeps_sb3s_path_rules(tmp_path):
    model = HFQL(OneStepEnv(), observation_bounds=(0, 1), grid=2, seed=0).learn(5)
    model.save(str(tmp_path / "deep" / "er" / "model"))  # str, no suffix, missing folders
    saved = tmp_path / "deep" / "er" / "model.zip"
    assert os.listdir(saved.parent) == ["model.zip"]
    assert_same_state(HFQL.load(saved), model)
    # the file's permissions are those of a file the user would open() there
    reference = tmp_path / "reference"
    reference.write_bytes(b"")
    assert saved.stat().st_mode == reference.stat().st_mode
    # overwriting an existing file replaces it whole
    model.learn(5)
    model.save(saved)
    assert_same_state(HFQL.load(saved), model)
    assert os.listdir(saved.parent) == ["model.zip"]


# -- the command line: every bad input is one line and exit code 2, before any training --------------
MCC = "MountainCarContinuous-v0"
BELOW_A_FILE = "is a file, not a folder, so nothing can be written below it; choose another path"
CLI_CASES = [
    (
        ["train", MCC, "--max-rules", "1000000000000"],
        "sb3-hfql: error: the rule base would need 2.0 PiB for its arrays (grid=2 over 2 inputs: 4 initial "
        "rules, max_rules=1,000,000,000,000, 3 candidate actions), above the limit of 2.0 GiB; lower grid or "
        "max_rules (a hierarchical rule base grows from a coarse grid), use fewer action_centres, or raise the "
        "limit with the environment variable SB3_HFQL_MEMORY_LIMIT (bytes)",
    ),
    (
        ["train", MCC, "--set", "gamma=[1]"],
        "sb3-hfql: error: gamma must be a number in [0, 1), got [1] (list)",
    ),
    (
        ["train", MCC, "--output", "afile/model"],
        f"sb3-hfql: error: the folder of --output afile/model.zip: afile {BELOW_A_FILE}",
    ),
    (
        ["train", MCC, "--monitor-dir", "afile/monitor"],
        f"sb3-hfql: error: --monitor-dir: afile {BELOW_A_FILE}",
    ),
    (
        ["train", MCC, "--checkpoint-freq", "100", "--output", "out", "--monitor-dir", "m"],
        None,  # fine: the checkpoint folder out_checkpoints can be made
    ),
    (
        ["train", MCC, "--tensorboard-log", "afile/tb"],
        f"sb3-hfql: error: --tensorboard-log: afile {BELOW_A_FILE}",
    ),
    (
        ["train", MCC, "--output", "folder"],
        "sb3-hfql: error: --output folder.zip is an existing folder; give a file name",
    ),
    (
        ["train", MCC, "--set", "grid=2.5"],
        "sb3-hfql: error: grid must be a whole number >= 2 (sets per input) or a list of one per input, got 2.5 (float)",
    ),
    (
        ["train", MCC, "--set", 'grid="7"'],
        "sb3-hfql: error: grid must be a whole number >= 2 (sets per input) or a list of one per input, got '7' (str)",
    ),
    (
        ["train", MCC, "--set", "splits_per_episode=2.5"],
        "sb3-hfql: error: splits_per_episode must be a whole number >= 0, got 2.5 (float)",
    ),
    (
        ["train", MCC, "--set", "min_samples=.nan"],
        "sb3-hfql: error: min_samples must be a whole number >= 0, got nan (float)",
    ),
    (
        ["train", MCC, "--exploration-fraction", "-0.1"],
        "sb3-hfql: error: exploration_fraction must be in [0, 1], got -0.1",
    ),
    (
        ["train", MCC, "--set", "observation_bounds=[-1e308,1e308]"],
        "sb3-hfql: error: observation_bounds on dimension(s) [0, 1] spans a width that does not fit in a float "
        "(low=[-1e+308, -1e+308], high=[1e+308, 1e+308]); give the range the inputs really take",
    ),
    (
        ["train", MCC, "--set", 'gamma="0.9"'],
        "sb3-hfql: error: gamma must be a number in [0, 1), got '0.9' (str)",
    ),
    (
        ["train", MCC, "--set", "action_centres=2.5"],
        "sb3-hfql: error: action_centres must be a count >= 2, or one count or list of values per action "
        "dimension, got 2.5 (float)",
    ),
    (
        ["train", MCC, "--set", 'learning_rate="0.1"'],
        "sb3-hfql: error: learning_rate must be a number, got '0.1' (zoo schedules are not read here)",
    ),
    (
        ["train", MCC, "--set", "action_centres=[[.nan,1]]"],
        "sb3-hfql: error: action_centres[0][0] must be a finite number, got nan",
    ),
    (
        ["train", MCC, "--set", "max_rules=.inf"],
        "sb3-hfql: error: max_rules must be a whole number >= 0 (the rule budget; None keeps a uniform grid), got inf (float)",
    ),
    (
        ["train", MCC, "--set", "max_rules=.nan"],
        "sb3-hfql: error: max_rules must be a whole number >= 0 (the rule budget; None keeps a uniform grid), got nan (float)",
    ),
    (
        ["train", MCC, "--seed", "-1"],
        "sb3-hfql train: error: argument --seed: seed must be a whole number in [0, 4294967295], got -1 "
        "(see 'sb3-hfql train --help')",
    ),
    (
        ["train", MCC, "--n-envs", "100000"],
        "sb3-hfql train: error: argument --n-envs: expected at most 256 environments, got 100000 "
        "(see 'sb3-hfql train --help')",
    ),
    (
        ["train", MCC, "--seed", str(2**64)],
        "sb3-hfql train: error: argument --seed: seed must be a whole number in [0, 4294967295], got "
        "18446744073709551616 (see 'sb3-hfql train --help')",
    ),
    (
        ["train", MCC, "--set", "seed=-1"],
        "sb3-hfql: error: seed must be a whole number in [0, 4294967295], got -1",
    ),
    (
        ["train", MCC, "--set", "n_envs=0"],
        "sb3-hfql: error: n_envs must be a whole number in [1, 256] (environments, as for --n-envs), got 0",
    ),
    (
        ["export", "model.zip", "afile/out"],
        f"sb3-hfql: error: the folder of OUT afile/out.json: afile {BELOW_A_FILE}",
    ),
    (["export", "model.zip", "folder"], None),  # folder.json and folder.npz are files: fine
    (["export", "model.zip", "exp"], "sb3-hfql: error: OUT exp.json is an existing folder; give a file name"),
    (
        ["plot", "model.zip", "--output-dir", "afile/plots"],
        f"sb3-hfql: error: --output-dir: afile {BELOW_A_FILE}",
    ),
    (
        ["evaluate", "model.zip", MCC, "--seed", "-3"],
        "sb3-hfql evaluate: error: argument --seed: seed must be a whole number in [0, 4294967295], got -3 "
        "(see 'sb3-hfql evaluate --help')",
    ),
    (
        ["rules", "model.zip", "--key-file", "nokey"],
        "sb3-hfql: error: key file nokey does not exist or is not a file",
    ),
    (
        ["rules", "model.zip", "--key-file", "afile"],
        "sb3-hfql: error: key file afile is empty; write the shared secret into it",
    ),
    (
        ["rules", "model.zip", "--key-file", "key"],
        "sb3-hfql: error: --key-file verifies exports, but model.zip is a .zip, which cannot be signed; "
        "export it with a key and load the export",
    ),
]


@pytest.fixture()
def cli_folder(tmp_path, monkeypatch):
    """A working folder with a regular file 'afile', folders 'folder.zip' and 'exp.json', a model
    and a key file; HFQL.learn refuses to run unless a case is expected to succeed."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "afile").write_bytes(b"")
    (tmp_path / "folder.zip").mkdir()
    (tmp_path / "exp.json").mkdir()
    (tmp_path / "key").write_bytes(b"secret\n")
    HFQL(MCC, grid=3).save(tmp_path / "model.zip")
    return tmp_path


@pytest.mark.parametrize("argv,message", CLI_CASES, ids=[" ".join(c[0]) for c in CLI_CASES])
def test_cli_bad_input(cli_folder, capsys, monkeypatch, argv, message):
    from sb3_hfql.cli import main

    if message is not None:
        monkeypatch.setattr(HFQL, "learn", lambda *a, **k: pytest.fail("training started"))
    before = sorted(os.listdir(cli_folder))
    code = main(argv + (["--steps", "20"] if argv[0] == "train" else []))
    err = capsys.readouterr().err
    if message is None:
        assert code == 0, err
        return
    assert code == 2
    assert err.splitlines() == [message]
    assert sorted(os.listdir(cli_folder)) == before  # nothing written


def test_cli_exploration_fraction_zero_trains(cli_folder, capsys):
    from sb3_hfql.cli import main

    code = main(["train", MCC, "--exploration-fraction", "0", "--steps", "300", "--output", "zero"])
    assert code == 0, capsys.readouterr().err
    model = HFQL.load(cli_folder / "zero.zip")
    assert model.num_timesteps == 300 and model.exploration_fraction == 0.0
    assert model.exploration_rate == model.exploration_final_eps


def test_cli_unwritable_folder(capsys, tmp_path, monkeypatch):
    """A folder this process cannot create files in (a chmod'ed folder; as root, /sys refuses)."""
    from sb3_hfql.cli import main

    folder = tmp_path / "locked"
    folder.mkdir()
    folder.chmod(0o500)
    if os.access(folder, os.W_OK):  # root: chmod does not bind
        folder = Path("/sys")
        if os.access(folder, os.W_OK) and not _refuses_files(folder):
            pytest.skip("no folder here refuses new files")
    monkeypatch.setattr(HFQL, "learn", lambda *a, **k: pytest.fail("training started"))
    code = main(
        [
            "train",
            MCC,
            "--output",
            str(folder / "model"),
            "--steps",
            "20",
            "--monitor-dir",
            str(tmp_path / "m"),
        ]
    )
    err = capsys.readouterr().err
    assert code == 2 and len(err.splitlines()) == 1
    assert f"the folder of --output {folder}/model.zip: cannot create files in {folder} (" in err
    assert "choose a writable folder" in err


def _refuses_files(folder: Path) -> bool:
    try:
        (folder / ".sb3-hfql-test").write_bytes(b"")
    except OSError:
        return True
    (folder / ".sb3-hfql-test").unlink()
    return False


def test_zip_members_are_size_checked_before_sb3_reads_them(kit, tmp_path, monkeypatch):
    monkeypatch.setenv("SB3_HFQL_MEMORY_LIMIT", "2000")  # below the size of this save's policy.pth
    with pytest.raises(
        ValueError,
        match=r"car\.zip.*is not an HFQL model: its member 'data' declares \d+\.\d KiB, above the memory limit of 2\.0 KiB",
    ):
        HFQL.load(kit.car_path)
    monkeypatch.delenv("SB3_HFQL_MEMORY_LIMIT")
    crowded = tmp_path / "crowded.zip"
    rewrite_zip(kit.car_path, crowded, {})
    with zipfile.ZipFile(crowded, "a") as archive:
        for k in range(100):
            archive.writestr(f"junk{k}", b"")
    with pytest.raises(
        ValueError,
        match=r"crowded\.zip.*is not an HFQL model: its zip directory lists 10\d entries in [\d,]+ bytes; an HFQL save holds at most 16",
    ):
        HFQL.load(crowded)


def test_cli_config_file_is_size_checked_before_reading(cli_folder, capsys, monkeypatch):
    from sb3_hfql.cli import main

    (cli_folder / "big.yml").write_bytes(b"gamma: 0.9\n" + b"#" * 1_000_000)
    monkeypatch.setattr(HFQL, "learn", lambda *a, **k: pytest.fail("training started"))
    assert main(["train", MCC, "--config", "big.yml"]) == 2
    assert capsys.readouterr().err.splitlines() == [
        "sb3-hfql: error: config file big.yml is larger than 1,000,000 bytes (is it the right file?)"
    ]
