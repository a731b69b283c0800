"""Recording under load, and replay timing.

    python tools/bench/recording.py [--seconds S] [--fps F] [--no-replay] [--json FILE]

A publisher process sends a 1920x1080 JPEG frame (a rendered camera frame, as the Image
type) at 30 fps (``--fps``) and a small JSON message at 1 kHz, each counted; a `zccm record`
process records them; the published and recorded counts are compared (the baseline: what
was published, in the same run). Then the recording is replayed at rate 1 and the replay's
own timing error (publish instant minus its target, per message) is reported, with the
inter-arrival error at a subscriber in another process against the recorded inter-arrivals.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import time
from itertools import pairwise
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent.parent
PUBLISHER = r'''
import json, sys, time
import numpy as np
from zccm.deploy.domain import load_domain, open_session
from zccm.model.message import Envelope
from zccm.components.images import encode
from zccm.sim.camera import PinholeCamera
from zccm.sim.render import Renderer
from zccm.interfaces.vision import Image
seconds, fps = float(sys.argv[1]), float(sys.argv[2])
frame = encode(Renderer(PinholeCamera()).render(np.array([0.0, 0.0, 0.3])), 0.0)
payload, header = frame.encode()
session = open_session(load_domain(None))
time.sleep(2.0)
image = session.declare_publisher("zccm/bench/camera/image",
                                  encoding=Image.wire_encoding())
small = session.declare_publisher("zccm/bench/sensor/count",
                                  encoding="application/json;bench.Count")
start = time.perf_counter()
frames = counts = 0
while (now := time.perf_counter() - start) < seconds:
    while counts < now * 1000:
        counts += 1
        small.put(json.dumps({"n": counts}), attachment=Envelope(time.time_ns(), 0, counts).pack())
    if frames < now * fps:
        frames += 1
        image.put(payload, attachment=Envelope(time.time_ns(), 0, frames, header).pack())
    time.sleep(0.0005)
time.sleep(1.0)
print(json.dumps({"frames": frames, "counts": counts, "jpeg_bytes": len(payload)}))
session.close()
'''


LISTENER = r'''
import json, sys, time
from zccm.deploy.domain import load_domain, open_session
arrivals = []
session = open_session(load_domain(None))
subscriber = session.declare_subscriber("zccm/bench/sensor/**", lambda s: arrivals.append(
    (time.monotonic_ns(), json.loads(s.payload.to_bytes())["n"])))
print("ready", flush=True)
sys.stdin.readline()
subscriber.undeclare()
print(json.dumps(arrivals))
session.close()
'''


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=60.0)
    parser.add_argument("--fps", type=float, default=30.0, help="JPEG frames per second")
    parser.add_argument("--no-replay", action="store_true", help="only the recording part")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args()
    env = dict(os.environ, ZCCM_PORT=os.environ.get("ZCCM_PORT", "17990"))
    out = Path("/tmp/zccm-bench-recording.mcap")
    recorder = subprocess.Popen([sys.executable, "-m", "zccm", "record", "-o", str(out),
                                 "--deployment", "bench", "--compression", "lz4"],
                                env=env, stderr=subprocess.PIPE, text=True)
    time.sleep(1.5)
    published = json.loads(subprocess.run([sys.executable, "-c", PUBLISHER, str(args.seconds),
                                           str(args.fps)],
                                          env=env, capture_output=True, text=True,
                                          check=True).stdout)
    recorder.send_signal(signal.SIGINT)
    recorder.wait(60)
    sys.path.insert(0, str(ROOT))
    from zccm.data.mcapfile import summarise as contents

    found = contents(out)
    recorded = {c.topic.rsplit("/", 2)[-2]: c.count for c in found.channels.values()}
    result = {"seconds": args.seconds, "fps": args.fps, "published_frames": published["frames"],
              "recorded_frames": recorded.get("camera", 0),
              "published_small": published["counts"], "recorded_small": recorded.get("sensor", 0),
              "jpeg_kib": published["jpeg_bytes"] / 1024, "file_mib": out.stat().st_size / 2**20}
    if not args.no_replay:
        result.update(replay_timing(out, env))
    print(json.dumps(result, indent=2))
    if args.json:
        args.json.write_text(json.dumps(result, indent=2))


def replay_timing(path: Path, env: dict[str, str]) -> dict[str, float]:
    """The player in this process, the subscriber in another (so neither waits for the
    other's GIL); both read the system's monotonic clock."""
    os.environ.update(env)
    from zccm.data.replay import Player
    from zccm.deploy.domain import load_domain, open_session

    listener = subprocess.Popen([sys.executable, "-c", LISTENER], env=env, text=True,
                                stdin=subprocess.PIPE, stdout=subprocess.PIPE)
    assert listener.stdout is not None and listener.stdin is not None
    listener.stdout.readline()
    session = open_session(load_domain(None))
    time.sleep(1.0)
    player = Player(session, path, rate=1.0, topics=["sensor/*"], end=20.0)
    samples = player.samples()
    recorded = {json.loads(s.payload)["n"]: s.log_ns for s in samples}
    player.run()
    time.sleep(1.0)
    session.close()
    listener.stdin.write("\n")
    listener.stdin.flush()
    arrivals = json.loads(listener.stdout.readline())
    listener.wait(10)
    errors = np.abs(player.stats.errors_ms)
    gaps = [abs((t1 - t0) - (recorded[n1] - recorded[n0])) / 1e6
            for (t0, n0), (t1, n1) in pairwise(arrivals) if n0 in recorded and n1 in recorded]
    return {"replayed": player.stats.published, "heard": len(arrivals),
            "publish_error_median_ms": float(np.median(errors)),
            "publish_error_p99_ms": float(np.percentile(errors, 99)),
            "interval_error_median_ms": statistics.median(gaps),
            "interval_error_p99_ms": float(np.percentile(gaps, 99))}


if __name__ == "__main__":
    main()
