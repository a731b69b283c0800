"""What the experiment tools share: one real `zccm launch` with its report read back, and
the Markdown table they print and write."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def launch(plan: Path, overrides: list[str], out: Path, port: int,
           timeout: float = 900) -> tuple[dict, float]:
    """(report.json, wall seconds) of launching ``plan`` with ``--set`` overrides."""
    command = [sys.executable, "-m", "zccm", "launch", str(plan), "--out", str(out)]
    for item in overrides:
        command += ["--set", item]
    started = time.perf_counter()
    result = subprocess.run(command, env=dict(os.environ, ZCCM_PORT=str(port)),
                            capture_output=True, text=True, timeout=timeout)
    wall = time.perf_counter() - started
    report = out / "report.json"
    if not report.exists():
        raise RuntimeError(f"{plan.name} {overrides}: no report\n{result.stderr[-3000:]}")
    return json.loads(report.read_text()), wall


def finish_table(lines: list[str], markdown: Path | None) -> None:
    table = "\n".join(lines) + "\n"
    print()
    print(table)
    if markdown:
        markdown.write_text(table)
