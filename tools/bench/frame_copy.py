"""What a 5K frame costs to take out of shared memory, and which payloads Zenoh's own pool takes.

    python tools/bench/frame_copy.py [--frames N]

1. ``to_bytes`` of a 5120x2880x3 frame held in a shared-memory chunk, timed in a fresh
   process with glibc's defaults and in one tuned as a zccm container that receives frames
   (``zccm.runtime.shm.reuse_freed_frames``); the median of N frames after the first.
2. Plain ``put`` of 1, 10 and 20 MiB payloads between two sessions with Zenoh's default
   settings: whether each arrived as shared memory (Zenoh's transport pool, 16 MiB by
   default) or over the network. Nothing says which, except the receiver's ``as_shm``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

SIZE = 5120 * 2880 * 3

TIME_COPY = """
import json, statistics, sys, time, zenoh
from zenoh import shm
if sys.argv[1] == "tuned":
    from zccm.runtime.shm import reuse_freed_frames
    reuse_freed_frames()
size, frames = int(sys.argv[2]), int(sys.argv[3])
provider = shm.ShmProvider.default_backend(size * 3 + 4096 * 4)
frame, times = bytes(size), []
for _ in range(frames + 1):
    chunk = provider.alloc(size, shm.GarbageCollect())
    chunk[0:size] = frame
    payload = zenoh.ZBytes(chunk)
    started = time.perf_counter()
    copy = payload.to_bytes()
    times.append(time.perf_counter() - started)
    del chunk, payload, copy
print(json.dumps(statistics.median(times[1:]) * 1e3))
"""


def copy_ms(mode: str, frames: int) -> float:
    out = subprocess.run([sys.executable, "-c", TIME_COPY, mode, str(SIZE), str(frames)],
                         capture_output=True, text=True, check=True)
    return float(out.stdout)


def zenoh_pool(sizes: list[int]) -> dict[int, bool]:
    """Payload size -> whether it arrived through shared memory."""
    import zenoh

    def config(listen: list[str], connect: list[str]) -> zenoh.Config:
        c = zenoh.Config()
        c.insert_json5("scouting/multicast/enabled", "false")
        c.insert_json5("listen/endpoints", json.dumps(listen))
        c.insert_json5("connect/endpoints", json.dumps(connect))
        return c

    endpoint = f"tcp/127.0.0.1:{os.environ.get('ZCCM_PORT', '17560')}"
    receiving = zenoh.open(config([endpoint], []))
    sending = zenoh.open(config([], [endpoint]))
    seen: dict[int, bool] = {}
    subscriber = receiving.declare_subscriber(
        "bench/pool", lambda s: seen.__setitem__(len(s.payload), s.payload.as_shm() is not None))
    publisher = sending.declare_publisher("bench/pool")
    while not publisher.matching_status.matching:
        time.sleep(0.01)
    for size in sizes:
        for _ in range(3):  # the pool is made lazily: the first payloads may precede it
            publisher.put(bytes(size))
            time.sleep(0.2)
    deadline = time.monotonic() + 5
    while len(seen) < len(sizes) and time.monotonic() < deadline:
        time.sleep(0.05)
    subscriber.undeclare()
    publisher.undeclare()
    sending.close()
    receiving.close()
    return seen


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--frames", type=int, default=10)
    args = parser.parse_args()
    plain, tuned = copy_ms("plain", args.frames), copy_ms("tuned", args.frames)
    print(f"to_bytes of a 5K frame from shared memory: {plain:.1f} ms with glibc's defaults,"
          f" {tuned:.1f} ms tuned as a zccm frame receiver ({plain / tuned:.1f}x)")
    mib = 1 << 20
    for size, shared in sorted(zenoh_pool([mib, 10 * mib, 20 * mib]).items()):
        print(f"plain put of {size // mib} MiB: arrived "
              f"{'through Zenoh`s shared-memory pool' if shared else 'over the network'}")


if __name__ == "__main__":
    main()
