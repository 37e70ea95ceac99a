"""Determinism across processes: the same seed learns the same rule base and q table.

A small script trains on the SB3 path (``HFQL.learn``, n_envs 1 and 4) and in the batched
engine (``sb3_hfql.batched.run_batch``) and saves every learned array. It runs twice, in two
fresh processes with different hash seeds and numba thread counts; the arrays must be equal
bit for bit, and a different seed must give a different table.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]

SCRIPT = textwrap.dedent(
    """
    import hashlib, json, sys
    import numpy as np
    from stable_baselines3.common.env_util import make_vec_env
    from sb3_hfql import HFQL
    from sb3_hfql.batched import LEARNER_BUFFERS, random_starts, run_batch, test_grid

    out_path = sys.argv[1]
    arrays = {}

    def sb3_run(tag, env_id, n_envs, seed, steps, **kwargs):
        env = make_vec_env(env_id, n_envs=n_envs, seed=seed, env_kwargs=kwargs.pop("env_kwargs", None))
        model = HFQL(env, seed=seed, **kwargs).learn(steps)
        for name, tensor in model.policy.state_dict().items():
            arrays[f"{tag}/{name}"] = tensor.numpy().copy()
        arrays[f"{tag}/n_rules"] = np.array(model.n_rules)

    hierarchical = dict(variant="HFQL", max_rules=40, min_samples=3, split_dims="widest")
    eager = dict(split_maturity=False, split_margin=0.0)  # grow within the short runs
    for n_envs in (1, 4):
        sb3_run(f"robotnav_n{n_envs}", "sb3_hfql/RobotNav-v0", n_envs, 0, 2400,
                expansion_policy="td_error", **hierarchical)
        sb3_run(f"car_n{n_envs}", "sb3_hfql/PaperMountainCar-v0", n_envs, 0, 2400,
                variant="HQL", max_rules=16, min_samples=3, trace_lambda=0.5, **eager,
                env_kwargs={"max_episode_steps": 150})
    sb3_run("robotnav_n4_seed1", "sb3_hfql/RobotNav-v0", 4, 1, 2400,
            expansion_policy="td_error", **hierarchical)

    starts = np.stack([random_starts(np.random.default_rng(lane // 2), 6) for lane in range(4)])
    result = run_batch(
        dict(membership="triangular", grid=2, max_rules=16, min_samples=3, learning_rate=0.2, **eager),
        starts, np.array([3, 3, 5, 5]), 0.1, test_grid(3), test_every=3, max_episode_steps=400,
    )
    for name in LEARNER_BUFFERS:
        arrays[f"batched/{name}"] = result.arrays[name]
    arrays["batched/curve_steps"] = result.curve_steps
    arrays["batched/env_steps"] = result.env_steps

    np.savez(out_path, **arrays)
    digest = hashlib.sha256()
    for key in sorted(arrays):
        digest.update(key.encode())
        digest.update(np.ascontiguousarray(arrays[key]).tobytes())
    print(json.dumps({"sha256": digest.hexdigest(), "keys": len(arrays)}))
    """
)


def _digest(arrays: dict[str, np.ndarray]) -> str:
    digest = hashlib.sha256()
    for key in sorted(arrays):
        digest.update(key.encode())
        digest.update(np.ascontiguousarray(arrays[key]).tobytes())
    return digest.hexdigest()


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    """The script's arrays from two processes (run side by side), and what each printed."""
    root = tmp_path_factory.mktemp("determinism")
    script = root / "train.py"
    script.write_text(SCRIPT)
    processes = []
    for index, (hash_seed, threads) in enumerate([("0", "1"), ("4242", "2")]):
        env = dict(os.environ, PYTHONHASHSEED=hash_seed, NUMBA_NUM_THREADS=threads)
        env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")])
        out = root / f"run{index}.npz"
        processes.append(
            (
                out,
                subprocess.Popen(
                    [sys.executable, str(script), str(out)],
                    cwd=root,
                    env=env,
                    stdout=subprocess.PIPE,
                    stderr=subprocess.PIPE,
                    text=True,
                ),
            )
        )
    runs = []
    for out, process in processes:
        # `make test` fills numba's cache first; cold, each process compiles every kernel (~2 CPU min)
        stdout, stderr = process.communicate(timeout=600)
        assert process.returncode == 0, stderr[-3000:]
        printed = json.loads(stdout.strip().splitlines()[-1])
        with np.load(out) as data:
            arrays = {key: data[key] for key in data.files}
        runs.append((arrays, printed))
    return runs


def test_both_processes_save_the_same_hash(two_runs):
    (a, printed_a), (b, printed_b) = two_runs
    assert printed_a == printed_b
    assert printed_a["sha256"] == _digest(a) == _digest(b)


@pytest.mark.parametrize(
    "prefix", ["robotnav_n1", "robotnav_n4", "car_n1", "car_n4", "robotnav_n4_seed1", "batched"]
)
def test_same_seed_same_arrays(two_runs, prefix):
    (a, _), (b, _) = two_runs
    keys = sorted(k for k in a if k.split("/")[0] == prefix)
    assert keys and keys == sorted(k for k in b if k.split("/")[0] == prefix)
    for key in keys:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


def test_the_runs_learned_something_seed_dependent(two_runs):
    (a, _), _ = two_runs
    for prefix in ("robotnav_n1", "robotnav_n4", "car_n1", "car_n4"):
        assert int(a[f"{prefix}/n_rules"]) > 4, prefix  # the rule bases grew
        assert not np.all(a[f"{prefix}/q"] == a[f"{prefix}/q"].flat[0]), prefix
    assert not np.array_equal(a["robotnav_n4/q"], a["robotnav_n4_seed1/q"])
    assert not np.array_equal(a["robotnav_n1/q"], a["robotnav_n4/q"])
    q = a["batched/q"]  # lanes 0, 1 share seed and starts; 2, 3 share another pair
    np.testing.assert_array_equal(q[0], q[1])
    np.testing.assert_array_equal(q[2], q[3])
    assert not np.array_equal(q[0], q[2])
