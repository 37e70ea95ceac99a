"""``sb3-hfql compile`` reaches every kernel a first model uses, so a later process compiles nothing.

The check runs in a fresh process on numba's usual cache (``make test`` fills it with
``sb3-hfql compile`` first, so this is quick there): after :func:`precompile`, it records every
signature each of sb3_hfql's compiled kernels holds, then trains and predicts as a new user
would. A kernel or argument type that precompile missed shows up as a new signature, whether
numba compiles it or loads it from a cache that another process filled.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

from sb3_hfql.cli import build_parser, main

REPO = Path(__file__).resolve().parents[1]

CHECK = textwrap.dedent(
    """
    import json, sys
    from numba.core.registry import CPUDispatcher
    from sb3_hfql.precompile import precompile

    def signatures():
        found = {}
        for name, module in list(sys.modules.items()):
            if not name.startswith("sb3_hfql"):
                continue
            for attribute, value in vars(module).items():
                if isinstance(value, CPUDispatcher):
                    key = f"{value.py_func.__module__}.{value.py_func.__name__}"
                    found.setdefault(key, set()).update(str(s) for s in value.signatures)
        return found

    precompile(engine=False)
    before = signatures()
    from sb3_hfql import HFQL
    for env_id in ("MountainCarContinuous-v0", "CartPole-v1", "FrozenLake-v1"):
        model = HFQL(env_id, seed=0).learn(300)
        model.predict(model.observation_space.sample(), deterministic=True)
        model.predict(model.observation_space.sample(), deterministic=False)
    grown = HFQL("sb3_hfql/PaperMountainCar-v0", variant="HFQL", max_rules=12, seed=0).learn(600)
    grown.predict(grown.observation_space.sample())
    after = signatures()
    print(json.dumps(sorted(k for k in after if after[k] - before.get(k, set()))))
    """
)


def _python(*args: str) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")])
    return subprocess.run(
        [sys.executable, *args], env=env, capture_output=True, text=True, timeout=900, check=False
    )


def test_after_precompile_a_first_model_needs_no_new_kernel():
    result = _python("-c", CHECK)
    assert result.returncode == 0, result.stderr[-2000:]
    assert json.loads(result.stdout.strip().splitlines()[-1]) == []


def test_compile_reports_then_finds_nothing_left():
    first = _python("-m", "sb3_hfql.cli", "compile", "--no-engine")
    assert first.returncode == 0, first.stderr[-2000:]
    assert first.stdout.startswith(("compiled ", "nothing to compile")) and "s of CPU)" in first.stdout
    again = _python("-m", "sb3_hfql.cli", "compile", "--no-engine")
    assert again.returncode == 0 and again.stdout.startswith(
        "nothing to compile: every kernel was in the cache"
    )


def test_compile_takes_no_positional_arguments(capsys):
    assert main(["compile", "MountainCar-v0"]) == 2
    assert "unrecognized arguments: MountainCar-v0" in capsys.readouterr().err
    assert build_parser().parse_args(["compile"]).no_engine is False
