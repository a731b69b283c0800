"""Replay's memory on a large recording of frames.

    python tools/bench/replay_memory.py [--gigabytes G] [--keep FILE]

A publisher process sends raw 1920x1080 bgr8 frames (the Image type, noise, so nothing
compresses them away) through Zenoh to a `zccm record` process until the recording holds
``--gigabytes`` (default 2.1) of messages; then `zccm replay --rate 0` plays it and its
maximum resident set size is read from the kernel (getrusage of the child). The baseline,
measured in the same run: the maximum RSS of `zccm replay` on a recording of one frame,
which is what the interpreter, Zenoh and one message cost.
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

ROOT = Path(__file__).resolve().parent.parent.parent
PUBLISHER = r'''
import sys, time
import numpy as np
from zccm.deploy.domain import load_domain, open_session
from zccm.model.message import Envelope
from zccm.interfaces.vision import Image
import zenoh
count = int(sys.argv[1])
rng = np.random.default_rng(0)
pixels = rng.integers(0, 256, (1080, 1920, 3), dtype=np.uint8).tobytes()
session = open_session(load_domain(None))
time.sleep(1.0)
publisher = session.declare_publisher("zccm/bench/camera/image",
                                      encoding=zenoh.Encoding(Image.wire_encoding()),
                                      congestion_control=zenoh.CongestionControl.BLOCK)
for k in range(count):
    payload, header = Image(stamp=k / 15, format="bgr8", width=1920, height=1080,
                            data=pixels).encode()
    publisher.put(payload, attachment=Envelope(time.time_ns(), time.time_ns(), k + 1,
                                               header).pack())
    time.sleep(1 / 15)
time.sleep(1.0)
session.close()
'''
FRAME_ON_FILE = 1920 * 1080 * 3 * 4 / 3  # base64 in foxglove.RawImage's JSON


def zccm(*args: str) -> list[str]:
    return [sys.executable, "-m", "zccm", *args]


def record(path: Path, frames: int, env: dict[str, str], compression: str) -> None:
    recorder = subprocess.Popen(zccm("record", "-o", str(path), "--deployment", "bench",
                                     "--compression", compression), env=env,
                                stderr=subprocess.PIPE, text=True)
    time.sleep(2.0)
    subprocess.run([sys.executable, "-c", PUBLISHER, str(frames)], env=env, check=True)
    recorder.send_signal(signal.SIGINT)
    recorder.communicate(timeout=120)


def replay_rss(path: Path, env: dict[str, str]) -> tuple[float, float]:
    """(max RSS in MB, wall s) of `zccm replay --rate 0` on ``path``, in a child of its own."""
    started = time.perf_counter()
    pid = os.fork()
    if pid == 0:  # a child whose only child is the replay, so its maxrss is the replay's
        result = subprocess.run(zccm("replay", "--rate", "0", str(path)), env=env,
                                capture_output=True, text=True)
        os._exit(result.returncode)
    _, status, usage = os.wait4(pid, 0)
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"zccm replay failed on {path}")
    return usage.ru_maxrss / 1024, time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--gigabytes", type=float, default=2.1)
    parser.add_argument("--keep", type=Path, help="keep the large recording here")
    parser.add_argument("--compression", default="zstd", choices=("zstd", "lz4", "none"))
    args = parser.parse_args()
    env = dict(os.environ, ZCCM_PORT=os.environ.get("ZCCM_PORT", "18770"))
    with tempfile.TemporaryDirectory(dir=ROOT / "out" if (ROOT / "out").is_dir() else None) \
            as scratch:
        small, large = Path(scratch) / "one.mcap", args.keep or Path(scratch) / "large.mcap"
        record(small, 1, env, args.compression)
        frames = int(args.gigabytes * 1e9 / FRAME_ON_FILE) + 1
        record(large, frames, env, args.compression)
        size = large.stat().st_size
        base, _ = replay_rss(small, env)
        peak, wall = replay_rss(large, env)
    print(f"recording: {size / 1e9:.2f} GB, {frames} raw 1080p frames, {args.compression}")
    print(f"zccm replay --rate 0: max RSS {peak:.0f} MB in {wall:.1f} s"
          f" ({size / 1e6 / wall:.0f} MB/s)")
    print(f"baseline, a recording of one frame: max RSS {base:.0f} MB;"
          f" ratio {peak / base:.2f}")


if __name__ == "__main__":
    main()
