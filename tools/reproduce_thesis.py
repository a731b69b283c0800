"""Run the thesis's simulated experiments and tabulate them beside the thesis's figures.

    python tools/reproduce_thesis.py [--out DIR] [--markdown FILE]

Each row is a real `zccm launch` of a deployment in deployments/, with its report.json read
back; nothing here computes a result of its own.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
THESIS = {  # max E_phi (m) and final distance (m), from the thesis presentation
    "H1": {"max_error": 0.014, "final_distance": 0.0114, "observations": 179},
    "H2": {"max_error": 0.076, "final_distance": None, "observations": 179},
    "H3": {"max_error": 0.236, "final_distance": None, "observations": 179},
}
RUNS = [
    ("H1", "thesis_h1.yaml", []),
    ("H2", "thesis_h2.yaml", []),
    ("H3", "thesis_h3.yaml", []),
    ("H1, R = 1.5", "thesis_wheels.yaml", []),
    ("H1, R = 1.8", "thesis_wheels.yaml", ["pioneer.wheel_radius_ratio=1.8"]),
]


def launch(plan: str, overrides: list[str], out: Path, port: int) -> tuple[dict, float]:
    command = [sys.executable, "-m", "zccm", "launch", str(ROOT / "deployments" / plan),
               "--out", str(out)]
    for item in overrides:
        command += ["--set", item]
    started = time.perf_counter()
    result = subprocess.run(command, env=dict(os.environ, ZCCM_PORT=str(port)),
                            capture_output=True, text=True, timeout=600)
    wall = time.perf_counter() - started
    report = out / "report.json"
    if not report.exists():
        raise RuntimeError(f"{plan} {overrides}: no report\n{result.stderr[-3000:]}")
    return json.loads(report.read_text()), wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "thesis")
    parser.add_argument("--markdown", type=Path, help="also write the table here")
    parser.add_argument("--only", nargs="*", help="labels to run (default: all)")
    args = parser.parse_args()
    lines = ["| experiment | observations (stage 1 + 2) | max E_phi (m) | thesis max E_phi |"
             " final distance (m) | thesis final distance | success | wall time (s) |",
             "|---|---:|---:|---:|---:|---:|---|---:|"]
    for index, (label, plan, overrides) in enumerate(RUNS):
        if args.only and label not in args.only:
            continue
        out = args.out / label.replace(" ", "").replace(",", "_").replace("=", "")
        report, wall = launch(plan, overrides, out, 17900 + index)
        thesis = THESIS.get(label, {})
        o = report["observations"]
        distances = ", ".join(f"{r['final_distance']:.4f}" for r in report["runs"])
        t_error = thesis.get("max_error")
        t_distance = thesis.get("final_distance")
        lines.append(
            f"| {label} | {o['total']} ({o['stage1']} + {o['stage2']}) |"
            f" {report['fit']['max_error']:.4f} | {t_error if t_error is not None else '-'} |"
            f" {distances} | {t_distance if t_distance is not None else '-'} |"
            f" {'yes' if report['success'] else 'no'} | {wall:.1f} |")
        print(lines[-1], flush=True)
    table = "\n".join(lines) + "\n"
    print()
    print(table)
    if args.markdown:
        args.markdown.write_text(table)


if __name__ == "__main__":
    main()
