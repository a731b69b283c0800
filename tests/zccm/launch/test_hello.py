"""The deployment `make run` launches by default runs to completion, losing nothing."""

from __future__ import annotations

from pathlib import Path

from tests.conftest import ROOT, Processes, read_launch


def test_hello_deployment(procs: Processes, tmp_path: Path) -> None:
    result = procs.run("launch", str(ROOT / "deployments" / "hello.yaml"), "--out", str(tmp_path))
    assert result.returncode == 0, result.stderr
    checker = read_launch(tmp_path)["instances"]["checker"]
    assert checker["result"] == {"received": 100, "gaps": 0, "sum": 5050.0}
