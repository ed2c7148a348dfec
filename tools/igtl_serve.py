#!/usr/bin/env python3
"""Stream synthetic B-mode frames from a pyigtl OpenIGTLinkServer (a real, independent
OpenIGTLink peer for tests and demos).

    .venv/bin/python tools/igtl_serve.py --port 18944 [--rate 20] [--duration 10]

Frame n (n = 0, 1, ...) is uint8, ``--cols`` scan lines (i) by ``--rows`` samples (j), sent as
a (1, rows, cols) array with pixel (j, i) = (16 j + i + n) mod 256, device name "Probe" and
timestamp 1700000000 + n / 8 s (exact in the 2^-32 fraction), so a receiver can check every
pixel. Frames are sent only while a client is connected; the process exits after --duration.
"""

import argparse
import sys
import time

import numpy as np
import pyigtl

BASE_TS = 1700000000.0


def frame(n, rows, cols):
    j = np.arange(rows, dtype=np.int64).reshape(rows, 1)
    i = np.arange(cols, dtype=np.int64).reshape(1, cols)
    return ((16 * j + i + n) % 256).astype(np.uint8).reshape(1, rows, cols)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--port", type=int, default=18944)
    ap.add_argument("--rate", type=float, default=20.0)
    ap.add_argument("--duration", type=float, default=10.0)
    ap.add_argument("--rows", type=int, default=16)
    ap.add_argument("--cols", type=int, default=32)
    args = ap.parse_args()
    server = pyigtl.OpenIGTLinkServer(port=args.port, local_server=True)
    print(f"serving on 127.0.0.1:{args.port}", flush=True)
    end = time.time() + args.duration
    n = 0
    while time.time() < end:
        if server.is_connected():
            msg = pyigtl.ImageMessage(frame(n, args.rows, args.cols), timestamp=BASE_TS + n / 8.0,
                                      device_name="Probe")
            server.send_message(msg, wait=False)
            n += 1
        time.sleep(1.0 / args.rate)
    server.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
