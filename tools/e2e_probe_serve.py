#!/usr/bin/env python3
"""Probe-stream peer for the end-to-end tests: a pyigtl OpenIGTLinkServer streaming the fixture
B-mode frames, with scripted faults.

    .venv/bin/python tools/e2e_probe_serve.py --port 18960 --frames fixtures/franka-sim/frames \
        [--rate 9] [--duration 30] [--stop-after S] [--corrupt-at N]
    .venv/bin/python tools/e2e_probe_serve.py --write-frames fixtures/franka-sim/frames

Serving: frame n (n = 0, 1, ... counted from the first connection) is file n mod count of the
sorted *.pgm files in --frames, sent as uint8 IMAGE (device "Probe", timestamp 0 so the receiver
stamps arrival). --stop-after S closes the server S seconds after the first connection (the
stream stops); --corrupt-at N sends, after frame N, one IMAGE message whose body has one byte
flipped after pyigtl computed its CRC-64 (a receiver must reject it as a bad CRC and carry on).
Prints "serving on 127.0.0.1:PORT" once listening.

--write-frames DIR writes the committed fixture frames (binary PGM, 48 scan lines x 64 samples):
f000-f005 out of contact (dark, column sums about 260, below mu_c = 2000), f006-f017 in contact
(a bright band in rows 8-55 over a bump of columns centred at 24 + 4 sin(k), sums up to ~5000).
Deterministic (no random numbers).
"""

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np
import pyigtl

ROWS, COLS = 64, 48


def fixture_frames():
    frames = []
    j = np.arange(ROWS).reshape(ROWS, 1)
    i = np.arange(COLS).reshape(1, COLS)
    base = (3 + (7 * j + 3 * i) % 3).astype(np.float64)  # 3..5, deterministic texture
    for k in range(18):
        img = base.copy()
        if k >= 6:
            centre = 24 + 4 * math.sin(k)
            bump = np.clip(1.0 - ((i - centre) / 14.0) ** 2, 0.0, 1.0)
            band = ((j >= 8) & (j < 56)).astype(np.float64)
            img = img + 110.0 * band * bump
        frames.append(np.clip(np.round(img), 0, 255).astype(np.uint8))
    return frames


def write_frames(out: Path):
    out.mkdir(parents=True, exist_ok=True)
    for k, f in enumerate(fixture_frames()):
        with open(out / f"f{k:03d}.pgm", "wb") as fh:
            fh.write(f"P5\n# contactus e2e fixture frame {k} (tools/e2e_probe_serve.py)\n{COLS} {ROWS}\n255\n".encode())
            fh.write(f.tobytes())
    print(f"wrote {len(fixture_frames())} frames to {out}")


def read_pgm(path: Path):
    data = path.read_bytes()
    tokens, pos = [], 0
    while len(tokens) < 4:
        while data[pos:pos + 1].isspace():
            pos += 1
        if data[pos:pos + 1] == b"#":
            while data[pos:pos + 1] not in (b"\n", b""):
                pos += 1
            continue
        start = pos
        while not data[pos:pos + 1].isspace():
            pos += 1
        tokens.append(data[start:pos])
    pos += 1
    w, h = int(tokens[1]), int(tokens[2])
    return np.frombuffer(data[pos:pos + w * h], dtype=np.uint8).reshape(h, w)


class CorruptImageMessage(pyigtl.ImageMessage):
    """An IMAGE message with one body byte flipped after the CRC was computed."""

    def pack(self):
        b = bytearray(super().pack())
        b[58 + 72 + 5] ^= 0x5A
        return bytes(b)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--port", type=int, default=18944)
    ap.add_argument("--frames", default=str(Path(__file__).resolve().parent.parent / "fixtures/franka-sim/frames"))
    ap.add_argument("--rate", type=float, default=9.0)
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--stop-after", type=float, default=None)
    ap.add_argument("--corrupt-at", type=int, default=None)
    ap.add_argument("--write-frames", default=None)
    args = ap.parse_args()
    if args.write_frames:
        write_frames(Path(args.write_frames))
        return 0
    frames = [read_pgm(p) for p in sorted(Path(args.frames).glob("*.pgm"))]
    if not frames:
        print(f"no frames in {args.frames}", file=sys.stderr)
        return 1
    server = pyigtl.OpenIGTLinkServer(port=args.port, local_server=True)
    print(f"serving on 127.0.0.1:{args.port}", flush=True)
    end = time.time() + args.duration
    first = None
    n = 0
    while time.time() < end:
        if server.is_connected():
            if first is None:
                first = time.time()
            if args.stop_after is not None and time.time() - first >= args.stop_after:
                print(f"stopping the stream after {n} frames", flush=True)
                break
            frame = frames[n % len(frames)]
            img = frame.reshape(1, *frame.shape)
            server.send_message(pyigtl.ImageMessage(img, timestamp=0, device_name="Probe"), wait=False)
            if args.corrupt_at is not None and n == args.corrupt_at:
                server.send_message(CorruptImageMessage(img, timestamp=0, device_name="Probe"), wait=False)
                print(f"sent a corrupt message after frame {n}", flush=True)
            n += 1
        time.sleep(1.0 / args.rate)
    server.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
