"""The two files a benchmark script leaves in benchmarks/results/: a markdown report and its raw JSON."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def write_report(
    output_dir: Path, stem: str, lines: list[str], args: argparse.Namespace, rows: list[dict]
) -> None:
    """``<stem>.md`` from lines and ``<stem>.json`` holding the arguments and the rows."""
    output_dir.mkdir(parents=True, exist_ok=True)
    (output_dir / f"{stem}.md").write_text("\n".join(lines) + "\n")
    raw = {"args": {k: str(v) for k, v in vars(args).items()}, "rows": rows}
    (output_dir / f"{stem}.json").write_text(json.dumps(raw, indent=1))
