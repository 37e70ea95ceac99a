"""Run every example in a fresh Python process and report how long each took (``make examples``).

Each example runs with this interpreter, in its own temporary folder (so it writes nothing
here), with matplotlib's Agg backend; ``--jobs`` of them run at a time. The exit code is
non-zero, and the failing examples are named, when any example fails or runs longer than
``--timeout`` seconds.

Run: python examples/run_all.py [--jobs 2] [NAME ...]   (names without .py; default: every example)
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parent


def example_paths(names: list[str]) -> list[Path]:
    """The examples to run: the named ones, or every .py file beside this script but itself."""
    every = sorted(path for path in EXAMPLES.glob("*.py") if path.name != Path(__file__).name)
    if not names:
        return every
    known = {path.stem: path for path in every}
    unknown = [name for name in names if name.removesuffix(".py") not in known]
    if unknown:
        raise SystemExit(f"unknown example(s) {unknown}; examples are {sorted(known)}")
    return [known[name.removesuffix(".py")] for name in names]


def run(path: Path, timeout: float) -> tuple[bool, float, str]:
    """(passed, seconds, output) of one example run in a temporary working folder."""
    env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONUNBUFFERED": "1"}
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix=f"{path.stem}_") as folder:
        try:
            result = subprocess.run(
                [sys.executable, str(path)],
                cwd=folder,
                env=env,
                stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT,
                text=True,
                timeout=timeout,
            )
        except subprocess.TimeoutExpired as error:
            output = error.stdout if isinstance(error.stdout, str) else (error.stdout or b"").decode()
            return False, time.perf_counter() - start, f"{output}\n(stopped after {timeout:g} s)"
    return result.returncode == 0, time.perf_counter() - start, result.stdout


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", metavar="NAME", help="examples to run (default: all)")
    parser.add_argument("--jobs", type=int, default=2, help="examples run at the same time")
    parser.add_argument("--timeout", type=float, default=300.0, help="seconds allowed per example")
    parser.add_argument("--verbose", action="store_true", help="print every example's output")
    args = parser.parse_args(argv)

    paths = example_paths(args.names)
    failed = []
    start = time.perf_counter()
    with ThreadPoolExecutor(max_workers=max(args.jobs, 1)) as pool:
        results = pool.map(lambda path: run(path, args.timeout), paths)
        for path, (passed, seconds, output) in zip(paths, results, strict=True):
            print(f"{'ok  ' if passed else 'FAIL'} {path.name:32s} {seconds:5.1f} s", flush=True)
            if args.verbose or not passed:
                print("    " + output.rstrip().replace("\n", "\n    "), flush=True)
            if not passed:
                failed.append(path.name)
    summary = f"{len(paths)} examples, {len(failed)} failed, in {time.perf_counter() - start:.1f} s"
    print(summary + (f": {', '.join(failed)}" if failed else ""))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
