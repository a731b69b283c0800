"""Two launches of one plan on a loaded machine: started at the same instant, and one
started while the other is live, ``--rounds`` times each.

Every round must end with exactly one launch running and the other exiting 1 with the
refusal that names the live launch and how to run a second copy; the running one must be
untouched (its instances still active after the refusal, then a clean Ctrl-C). Processes
spinning on the CPU share the machine with them (tools/under_load.py).

    python tools/claim_races.py [--rounds N] [--hogs N] [--plan PLAN]
    python tools/claim_races.py --across-hosts [--rounds N] [--plan PLAN]

``--across-hosts``: on test hosts in network namespaces (tools/netlab.py, needs root), node
managers on robot and station and a launch of the plan from each of two operator hosts, the
second started 0 to 2 s after the first (0 and 0.5 s among them): exactly one must run,
the other exit 1 with a refusal that names the live launch.
"""

from __future__ import annotations

import argparse
import os
import random
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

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


def across_hosts(plan: Path, rounds: int) -> int:
    """Rounds that went wrong, of ``rounds`` across hosts; each is printed."""
    from netlab import Lab

    rng = random.Random(7)
    staggers = ([0.0, 0.5] + [rng.uniform(0.0, 2.0) for _ in range(rounds)])[:rounds]
    failures = 0
    with Lab() as lab, tempfile.TemporaryDirectory() as scratch:
        for host in ("robot", "station", "operator", "operator2"):
            lab.host(host)
        domain = Path(scratch) / "domain.yaml"
        robot, station = lab.hosts["robot"], lab.hosts["station"]
        domain.write_text(f"lease: 3\ninsecure: true\nnodes:\n  robot: {{listen: [tcp/{robot}"
                          f":7447]}}\n  station: {{listen: [tcp/{station}:7447], connect: "
                          f"[tcp/{robot}:7447]}}\n")
        for other in ("station", "operator", "operator2"):
            lab.wait_reachable(other, "robot")
        for node in ("robot", "station"):
            manager = lab.start(node, [sys.executable, "-m", "zccm", "node", node, "--domain",
                                       str(domain)], cwd=ROOT, stdout=subprocess.DEVNULL,
                                stderr=subprocess.PIPE)
            assert manager.stderr is not None
            while "ready" not in manager.stderr.readline():
                pass
            threading.Thread(target=manager.stderr.read, daemon=True).start()
        for k, stagger in enumerate(staggers):
            problem = host_round(lab, domain, plan, stagger, Path(scratch) / str(k))
            failures += bool(problem)
            print(f"  round {k + 1}, the second {stagger:.2f} s after the first: "
                  f"{problem or 'one running, the other refused'}", flush=True)
    print(f"across hosts: {rounds - failures} of {rounds} rounds with exactly one launch "
          "running and the other refused", flush=True)
    return failures


def host_round(lab: Any, domain: Path, plan: Path, stagger: float, out: Path) -> str:
    """Empty if the round went as it must, else what went wrong."""
    def start(host: str, name: str) -> subprocess.Popen[str]:
        return lab.start(host, [sys.executable, "-m", "zccm", "launch", str(plan), "--domain",
                                str(domain), "--out", str(out / name)], cwd=ROOT,
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)

    first = start("operator", "a")
    time.sleep(stagger)
    second = start("operator2", "b")
    said: dict[subprocess.Popen[str], list[str]] = {first: [], second: []}
    for process in said:
        threading.Thread(target=lambda p=process: said[p].extend(p.stderr), daemon=True).start()
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not any(
                "instances active" in "".join(lines) for lines in said.values()):
            if first.poll() is not None and second.poll() is not None:
                break
            time.sleep(0.05)
        time.sleep(3.0)  # what a late loser would do, it has done by now
        ended = [p for p in said if p.poll() is not None]
        if len(ended) != 1:
            return (f"{len(ended)} of the two launches ended: "
                    + " | ".join("".join(lines)[-200:] for lines in said.values()))
        [loser] = ended
        winner = second if loser is first else first
        text = "".join(said[loser])
        if loser.returncode != 1 or ("is already live" not in text and "NodeBusy" not in text):
            return f"the refused launch exited {loser.returncode}: {text[-300:]}"
        if "instances active" not in "".join(said[winner]):
            return "the running launch never came up"
        os.killpg(winner.pid, signal.SIGINT)
        try:
            code = winner.wait(120)
        except subprocess.TimeoutExpired:
            return f"the running launch did not end within 120 s of Ctrl-C: " \
                   f"{''.join(said[winner])[-600:]}"
        if code != 130:
            return f"the running launch exited {code} on Ctrl-C: {''.join(said[winner])[-300:]}"
        return ""
    finally:
        for process in said:
            if process.poll() is None:
                os.killpg(process.pid, signal.SIGKILL)
            process.wait(30)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=20)
    parser.add_argument("--hogs", type=int, default=2)
    parser.add_argument("--plan", type=Path, default=ROOT / "deployments" / "thesis_h1.yaml")
    parser.add_argument("--across-hosts", action="store_true",
                        help="two operator hosts in network namespaces (needs root)")
    args = parser.parse_args()
    if args.across_hosts:
        sys.exit(1 if across_hosts(args.plan, args.rounds) else 0)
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
