"""``sb3-hfql compile`` fills numba's cache, so that a later process compiles nothing."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

from sb3_hfql.cli import build_parser, main
from sb3_hfql.compile_notice import MESSAGE

REPO = Path(__file__).resolve().parents[1]

# The README's example at a few steps, a Discrete-action task, and predict, in a new process.
FIRST_USE = textwrap.dedent(
    """
    from sb3_hfql import HFQL
    for env_id in ("MountainCarContinuous-v0", "CartPole-v1"):
        model = HFQL(env_id, seed=0).learn(300)
        model.predict(model.observation_space.sample(), deterministic=True)
    """
)


def _python(code_or_args: list[str], cache: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")])
    return subprocess.run(
        [sys.executable, *code_or_args], env=env, capture_output=True, text=True, timeout=600, check=False
    )


def test_compile_then_a_fresh_process_compiles_nothing(tmp_path):
    cache = tmp_path / "numba_cache"
    first = _python(["-m", "sb3_hfql.cli", "compile", "--no-engine"], cache)
    assert first.returncode == 0, first.stderr[-2000:]
    assert first.stdout.startswith("compiled ") and " kernels (" in first.stdout
    assert MESSAGE in first.stderr  # it really compiled: the cache folder was empty
    assert any(cache.rglob("*.nbi"))

    later = _python(["-c", FIRST_USE], cache)
    assert later.returncode == 0, later.stderr[-2000:]
    assert MESSAGE not in later.stderr  # the notice fires on any compilation of our kernels

    again = _python(["-m", "sb3_hfql.cli", "compile", "--no-engine"], cache)
    assert again.returncode == 0 and again.stdout.startswith("nothing to compile")


def test_compile_takes_no_positional_arguments(capsys):
    assert main(["compile", "MountainCar-v0"]) == 2
    assert "unrecognized arguments: MountainCar-v0" in capsys.readouterr().err
    assert build_parser().parse_args(["compile"]).no_engine is False
