"""Two launches of one plan on a loaded machine: started at the same instant, and one
started while the other is live, ``--rounds`` times each.

Every round must end with exactly one launch running and the other exiting 1 with the
refusal that names the live launch and how to run a second copy; the running one must be
untouched (its instances still active after the refusal, then a clean Ctrl-C). Processes
spinning on the CPU share the machine with them (tools/under_load.py).

    python tools/claim_races.py [--rounds N] [--hogs N] [--plan PLAN]
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from launching import ROOT
from under_load import spinning

REFUSAL = "is already live: node"


def zccm(*args: str, port: int) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", "zccm", *args], cwd=ROOT, text=True,
                            env=dict(os.environ, ZCCM_PORT=str(port)),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True)


def active(port: int, deployment: str, count: int) -> bool:
    listed = zccm("list", port=port).communicate(timeout=120)[0]
    return sum(deployment in line and "active" in line for line in listed.splitlines()) >= count


def one_round(plan: Path, deployment: str, instances: int, together: bool, out: Path,
              port: int) -> str:
    """Empty if the round went as it must, else what went wrong."""
    first = zccm("launch", str(plan), "--out", str(out / "a"), port=port)
    if not together:
        deadline = time.monotonic() + 120
        while not active(port, deployment, instances):
            if time.monotonic() > deadline or first.poll() is not None:
                return "the first launch never came up"
    second = zccm("launch", str(plan), "--out", str(out / "b"), port=port)
    try:
        deadline = time.monotonic() + 120
        while first.poll() is None and second.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        ended = [p for p in (first, second) if p.poll() is not None]
        if len(ended) != 1:
            return f"{len(ended)} of the two launches ended"
        [loser] = ended
        winner = second if loser is first else first
        err = loser.communicate()[1]
        if loser.returncode != 1 or REFUSAL not in err or "ZCCM_PORT=PORT" not in err:
            return f"the refused launch exited {loser.returncode}: {err[-300:]}"
        deadline = time.monotonic() + 120
        while not active(port, deployment, instances):
            if time.monotonic() > deadline:
                return "the running launch lost its instances"
        if winner.poll() is not None:
            return "the running launch ended"
        os.killpg(winner.pid, signal.SIGINT)
        if winner.wait(120) != 130:
            return f"the running launch exited {winner.returncode} on Ctrl-C"
        return ""
    finally:
        for process in (first, second):
            if process.poll() is None:
                os.killpg(process.pid, signal.SIGKILL)
            process.communicate()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=20)
    parser.add_argument("--hogs", type=int, default=2)
    parser.add_argument("--plan", type=Path, default=ROOT / "deployments" / "thesis_h1.yaml")
    args = parser.parse_args()
    sys.path.insert(0, str(ROOT))
    from zccm.deploy.plan import load_plan

    plan = load_plan(args.plan)
    port = 17600 + os.getpid() % 1000
    failures = 0
    with spinning(args.hogs), tempfile.TemporaryDirectory() as scratch:
        for together in (True, False):
            what = "at the same instant" if together else "beside a live launch"
            good = 0
            for k in range(args.rounds):
                problem = one_round(args.plan, plan.name, len(plan.instances), together,
                                    Path(scratch) / f"{together}-{k}", port)
                good += not problem
                if problem:
                    print(f"  round {k + 1}: {problem}", flush=True)
            failures += args.rounds - good
            print(f"{what}: {good} of {args.rounds} rounds with exactly one launch running "
                  f"and the other refused (load average {os.getloadavg()[0]:.1f})", flush=True)
    sys.exit(1 if failures else 0)


if __name__ == "__main__":
    main()
