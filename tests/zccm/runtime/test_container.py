"""`zccm container` started with what its launcher would never send: one clear line and
exit 2 before any session opens, whether the assignment is not one or names a type this
host cannot import."""

from __future__ import annotations

import subprocess
import sys

from tests.conftest import PLANS
from zccm.deploy.plan import load_plan
from zccm.wire.protocol import Assignment


def run_container(stdin: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "zccm", "container"], input=stdin,
                          capture_output=True, text=True, timeout=60)


def test_a_stdin_that_is_not_an_assignment() -> None:
    result = run_container('{"node": "robot"}')
    assert result.returncode == 2
    assert result.stderr.startswith("error: `zccm container` reads the assignment its"
                                    " launcher sends")
    assert "Traceback" not in result.stderr


def test_a_part_whose_type_this_host_lacks() -> None:
    part = load_plan(PLANS / "two_nodes.yaml").part("robot").model_dump(mode="json")
    part["instances"][0]["type"] = "nowhere_here:Talker"
    assignment = Assignment(node="robot", part=part, search_path=str(PLANS), domain={},
                            out_dir="/tmp")
    result = run_container(assignment.encode()[0].decode())
    assert result.returncode == 2
    assert result.stderr.strip() == (
        "error: node robot: component type 'nowhere_here:Talker': cannot import module"
        " 'nowhere_here': No module named 'nowhere_here'")
