"""First use: the README example's first ``learn`` and ``predict`` from a cold numba cache and a warm one.

Run (the committed results):

    .venv/bin/python benchmarks/first_use.py

Each measurement is a fresh Python process (``subprocess``) running the README example,
``HFQL("MountainCarContinuous-v0", seed=0).learn(50_000)`` then one ``predict``, and timing the
import, the model's construction, the ``learn`` and the first ``predict``. ``cold`` points
``NUMBA_CACHE_DIR`` at a new empty folder, so numba compiles every kernel (a fresh install);
``warm`` runs again with that folder, now holding the cache (every later run). The stderr of each
run is searched for the compile notice (``sb3_hfql.compile_notice.MESSAGE``), which must appear in
the cold run only. ``--steps`` shortens the ``learn`` (the committed file uses the README's
50,000). Writes ``benchmarks/results/first_use.md`` (``--output`` elsewhere) and its JSON.

CI smoke (500 steps, the warm run only, with the numba cache as it is; writes
``first_use_quick.md``, never the committed file):

    .venv/bin/python benchmarks/first_use.py --quick --output /tmp/first_use_quick.md
Wall-clock seconds on a shared machine vary with its load; the CPU seconds (``time.process_time``
of the measured process) vary less.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_OUTPUT = ROOT / "benchmarks" / "results" / "first_use.md"

# The measured child: the README example's learn and a first predict, each timed.
CHILD = textwrap.dedent(
    """
    import json, sys, time
    start = time.perf_counter()
    from sb3_hfql import HFQL
    imported = time.perf_counter()
    model = HFQL("MountainCarContinuous-v0", seed=0)
    built = time.perf_counter()
    model.learn({steps})
    learned = time.perf_counter()
    model.predict(model.observation_space.sample(), deterministic=True)
    predicted = time.perf_counter()
    print(json.dumps({{
        "import": imported - start, "construct": built - imported, "learn": learned - built,
        "first_predict": predicted - learned, "total": predicted - start, "cpu": time.process_time(),
    }}))
    """
)


def measure(cache_dir: Path | None, steps: int) -> dict:
    """One fresh process's timings with ``NUMBA_CACHE_DIR=cache_dir`` (None: as it is), and how many
    times it printed the compile notice."""
    from sb3_hfql.compile_notice import MESSAGE

    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    if cache_dir is not None:
        env["NUMBA_CACHE_DIR"] = str(cache_dir)
    result = subprocess.run(
        [sys.executable, "-c", CHILD.format(steps=steps)],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    if result.returncode != 0:
        raise SystemExit(f"the measured run failed:\n{result.stderr[-3000:]}")
    timings = json.loads(result.stdout.strip().splitlines()[-1])
    timings["notice"] = result.stderr.count(MESSAGE)
    return timings


def measure_precompile(cache_dir: Path) -> dict:
    """``sb3-hfql compile`` (sb3_hfql.precompile: every kernel, the batched engine included) in a
    fresh process with ``NUMBA_CACHE_DIR=cache_dir``: its kernels, seconds and CPU seconds."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "NUMBA_CACHE_DIR": str(cache_dir)}
    code = "import json; from sb3_hfql.precompile import precompile; print(json.dumps(precompile()))"
    result = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True, check=False
    )
    if result.returncode != 0:
        raise SystemExit(f"sb3-hfql compile failed:\n{result.stderr[-3000:]}")
    return json.loads(result.stdout.strip().splitlines()[-1])


def report(rows: dict[str, dict], steps: int, command: str, precompiled: dict | None = None) -> str:
    lines = [
        "# First use: cold vs warm numba cache",
        "",
        f"`{command}` ({platform.python_version()}, {platform.machine()}, {os.cpu_count()} CPUs; "
        f"wall-clock seconds of one fresh process each).",
        "",
        f'The README example: `HFQL("MountainCarContinuous-v0", seed=0).learn({steps:_})`, then one '
        "`predict`. Cold: an empty `NUMBA_CACHE_DIR` (a fresh install: every kernel compiles). Warm: the "
        "same folder again (every later run). After `sb3-hfql compile`: another empty folder, filled "
        "first by `sb3-hfql compile` in its own process.",
        "",
        "| cache | import | construct | learn | first predict | total | CPU seconds | compile notice lines |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for name, row in rows.items():
        lines.append(
            f"| {name} | {row['import']:.1f} | {row['construct']:.1f} | {row['learn']:.1f} | "
            f"{row['first_predict']:.1f} | {row['total']:.1f} | {row['cpu']:.1f} | {row['notice']} |"
        )
    if "cold" not in rows:  # --quick
        return "\n".join([*lines, "", "Quick smoke: the warm run only, with the numba cache as it is.", ""])
    cold, warm = rows["cold"], rows["warm"]
    lines += [
        "",
        f"Cold / warm: {cold['total'] / warm['total']:.1f}x wall-clock, {cold['cpu'] / warm['cpu']:.1f}x CPU "
        "(the process's own CPU time, less sensitive to what else runs on the machine). Compilation is numba's, once per "
        "machine (per cache folder): the cold run prints one line on stderr as it starts "
        "(`sb3_hfql.compile_notice`); the warm run prints none.",
        "",
    ]
    if precompiled is not None:
        lines += [
            f"`sb3-hfql compile` itself (every kernel, the batched engine of `paper_table1.py` included): "
            f"{precompiled['kernels compiled']:.0f} kernels in {precompiled['seconds']:.1f} s, "
            f"{precompiled['cpu seconds']:.1f} s of CPU, once per install.",
            "",
        ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=50_000, help="learn steps (the README's 50,000)")
    parser.add_argument("--output", type=Path, default=None, help="the Markdown report")
    parser.add_argument("--quick", action="store_true", help="CI smoke: 500 steps, the warm run only")
    args = parser.parse_args(argv)
    if args.quick:
        args.steps = 500
        args.output = args.output or DEFAULT_OUTPUT.with_name("first_use_quick.md")
        if args.output.resolve() == DEFAULT_OUTPUT.resolve():
            parser.error("--quick never writes the committed results: pass another --output")
    args.output = args.output or DEFAULT_OUTPUT
    command = "python benchmarks/first_use.py" + (
        " --quick" if args.quick else (f" --steps {args.steps}" if args.steps != 50_000 else "")
    )
    precompiled = None
    if args.quick:
        rows = {"warm": measure(None, args.steps)}
    else:
        with tempfile.TemporaryDirectory(prefix="sb3_hfql_numba_cache_") as folder:
            rows = {"cold": measure(Path(folder), args.steps), "warm": measure(Path(folder), args.steps)}
        with tempfile.TemporaryDirectory(prefix="sb3_hfql_numba_cache_") as folder:
            precompiled = measure_precompile(Path(folder))
            rows["after `sb3-hfql compile`"] = measure(Path(folder), args.steps)
    text = report(rows, args.steps, command, precompiled)
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(text)
    args.output.with_suffix(".json").write_text(
        json.dumps({"command": command, "steps": args.steps, "runs": rows, "compile": precompiled}, indent=2)
        + "\n"
    )
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
