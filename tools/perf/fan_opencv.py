#!/usr/bin/env python3
"""The fan resampler's reference for tools/perf/run.sh: OpenCV's `cv2.remap` (INTER_LINEAR,
BORDER_CONSTANT 0) with the source coordinates of the core's table, on the same frames.

    fan_opencv.py check DIR                          # every set: ours against cv2.remap
    fan_opencv.py time DIR SET CALLS [--threads N]   # SET's frames CALLS times; JSON out
    fan_opencv.py remap DIR SET CALLS                # CALLS remaps, one thread, untimed (callgrind)

DIR is what `perf_fan write` made (lab/examples/perf_fan.rs: index.json and per set
SET.frames.npy, SET.ours.npy, SET.map_x.npy, SET.map_y.npy, SET.kind.npy, SET.fan_mask.npy).

check: for every frame of every set, ours against OpenCV, per sample kind (SET.kind.npy), within
TOLERANCE (1 LSB) on every sample, else the check fails:
- `plain` (all four neighbours in the fan) and `zero` (the table's 0: outside the image or no
  neighbour in the fan; the map points far outside): against cv2.remap(frame, map_x, map_y);
- `edge` (some neighbour outside the fan): the core gives such a neighbour no weight and
  renormalises the others (core/src/fan.rs, "A sample whose bilinear neighbourhood ..."), which
  a plain remap does not do; against OpenCV's form of the same rule, cv2.remap of the image
  inside the fan over cv2.remap of the fan's mask (SET.fan_mask.npy), float32, rounded. The plain
  remap's difference there is reported, not judged.
Reported beside, not judged: ours against an exact bilinear interpolation (float64 numpy at the
same positions, rounded), and against cv2.remap through the fixed-point maps of
cv2.convertMaps (CV_16SC2: positions on a 1/32-pixel grid), which differ by several LSB where
the image is steep.

time: per-call time of cv2.remap into a preallocated output, each call timed alone with
perf_counter_ns (the Python call's overhead, well under a microsecond, included), the frames
cycled, a tenth of the calls as warm-up; the median. `--threads 1` is cv2.setNumThreads(1)
(single-threaded, as ours); without it OpenCV's default. The float32 maps only: the
fixed-point maps of cv2.convertMaps (1/32 pixel) differ from ours by up to several LSB, so they
are not the same computation.
"""

import argparse
import json
import os
import sys
import time

import numpy as np

try:
    import cv2
except ImportError as e:  # the harness installs it (tools/perf/requirements-fan.txt)
    sys.exit(f"error: OpenCV is missing ({e}): tools/perf/run.sh installs tools/perf/requirements-fan.txt into .venv-perf")

TOLERANCE = 1  # LSB, on the plain and outside samples
KINDS = {0: "outside", 1: "plain", 2: "edge"}  # "outside": the table's 0 (SET.kind.npy's 0)


def load(d, name):
    f = lambda what: np.load(os.path.join(d, f"{name}.{what}.npy"))
    return f("frames"), f("ours"), f("map_x"), f("map_y"), f("kind"), f("fan_mask")


def remap(frame, m1, m2, dst=None):
    return cv2.remap(frame, m1, m2, cv2.INTER_LINEAR, dst=dst, borderMode=cv2.BORDER_CONSTANT, borderValue=0)


def renormalised(frame, mask, mx, my):
    """The table's edge rule in OpenCV: remap of the image inside the fan over remap of the fan's
    mask (float32), rounded; 0 where no neighbour is in the fan."""
    m = mask.astype(np.float32)
    num = remap(frame.astype(np.float32) * m, mx, my)
    den = remap(m, mx, my)
    with np.errstate(invalid="ignore", divide="ignore"):
        v = np.where(den > 0, num / den, 0)
    return np.floor(v + 0.5).astype(np.int64)


def exact(frame, mx, my):
    """Bilinear interpolation in float64 at the map's positions (0 outside), rounded."""
    h, w = frame.shape
    x, y = mx.astype(np.float64), my.astype(np.float64)
    inside = (x >= 0) & (x <= w - 1) & (y >= 0) & (y <= h - 1)
    c0 = np.clip(np.floor(x), 0, w - 2).astype(np.int64)
    r0 = np.clip(np.floor(y), 0, h - 2).astype(np.int64)
    fx, fy = x - c0, y - r0
    p = frame.astype(np.float64)
    v = (
        (1 - fx) * (1 - fy) * p[r0, c0]
        + fx * (1 - fy) * p[r0, c0 + 1]
        + (1 - fx) * fy * p[r0 + 1, c0]
        + fx * fy * p[r0 + 1, c0 + 1]
    )
    return np.where(inside, np.floor(v + 0.5), 0).astype(np.int64)


class Tally:
    """Max difference and counts of differing samples, per sample kind, summed over frames."""

    def __init__(self):
        self.t = {k: {"samples": 0, "max": 0, "differ": 0, "over_tolerance": 0} for k in KINDS.values()}

    def add(self, diff, kind):
        for k, name in KINDS.items():
            d = diff[:, kind == k]
            t = self.t[name]
            t["samples"] += int(d.size)
            t["max"] = max(t["max"], int(d.max(initial=0)))
            t["differ"] += int((d != 0).sum())
            t["over_tolerance"] += int((d > TOLERANCE).sum())

    def __getitem__(self, k):
        return self.t[k]

    def line(self, k):
        t = self.t[k]
        return f"max {t['max']}, {t['differ']} of {t['samples']} differ"


def check(d):
    index = json.load(open(os.path.join(d, "index.json")))
    print(f"==> cv2 {cv2.__version__} (numpy {np.__version__}): ours against cv2.remap (INTER_LINEAR, "
          f"BORDER_CONSTANT 0, float32 maps), within {TOLERANCE} LSB on every sample")
    failed = []
    tallies = {w: Tally() for w in ("remap", "renormalised", "fixed", "exact")}
    frames_total = 0
    for s in index["sets"]:
        name = s["name"]
        frames, ours, mx, my, kind, mask = load(d, name)
        m1, m2 = cv2.convertMaps(mx, my, cv2.CV_16SC2)
        o = ours.astype(np.int64)
        per = {w: Tally() for w in tallies}
        for k, f in enumerate(frames):
            ref = {
                "remap": remap(f, mx, my).astype(np.int64),
                "renormalised": renormalised(f, mask, mx, my),
                "fixed": remap(f, m1, m2).astype(np.int64),
                "exact": exact(f, mx, my),
            }
            for w, r in ref.items():
                diff = np.abs(o[k] - r)[None]
                per[w].add(diff, kind)
                tallies[w].add(diff, kind)
        frames_total += len(frames)
        bad = [f"{k} {per['remap'].line(k)}" for k in ("plain", "outside") if per["remap"][k]["max"] > TOLERANCE]
        if per["renormalised"]["edge"]["max"] > TOLERANCE:
            bad.append(f"edge (renormalised) {per['renormalised'].line('edge')}")
        print(f"  {name:>9} {s['width']}x{s['height']} x{s['frames']}: plain {per['remap'].line('plain')}; "
              f"edge {per['renormalised'].line('edge')} (plain remap there: max {per['remap']['edge']['max']})"
              + ("  FAIL" if bad else ""))
        if bad:
            failed.append(f"{name}: " + "; ".join(bad))
    t = tallies
    print(f"==> {frames_total} frames, {t['remap']['plain']['samples'] // frames_total} plain + "
          f"{t['remap']['edge']['samples'] // frames_total} edge + {t['remap']['outside']['samples'] // frames_total} "
          f"zero samples per frame on average")
    print(f"  plain samples (all four neighbours in the fan), ours vs cv2.remap: {t['remap'].line('plain')}")
    print(f"  zero samples (outside the image or the fan), ours vs cv2.remap: {t['remap'].line('outside')}")
    print(f"  edge samples, ours vs cv2.remap of the image over cv2.remap of the fan's mask: "
          f"{t['renormalised'].line('edge')}")
    print(f"  edge samples, ours vs plain cv2.remap (neighbours outside the fan blended in; not judged): "
          f"{t['remap'].line('edge')}")
    print(f"  for reference, not judged: ours vs cv2.remap with cv2.convertMaps maps (CV_16SC2, 1/32 px): "
          f"plain {t['fixed'].line('plain')}; ours vs exact float64 bilinear: plain {t['exact'].line('plain')}")
    summary = {w: t[w].t for w in t}
    summary["frames"] = frames_total
    summary["tolerance_lsb"] = TOLERANCE
    print(json.dumps({"check": summary}))
    if failed:
        sys.exit("error: ours differs from OpenCV by more than the tolerance: " + " | ".join(failed))


def time_set(d, name, calls, threads):
    if threads is not None:
        cv2.setNumThreads(threads)
    frames, _, m1, m2, _, _ = load(d, name)
    dst = np.empty(m1.shape, np.uint8)
    n = len(frames)
    frames = [np.ascontiguousarray(f) for f in frames]
    warm = max(1, calls // 10)
    samples = []
    interp, border = cv2.INTER_LINEAR, cv2.BORDER_CONSTANT
    clock = time.perf_counter_ns
    for i in range(warm + calls):
        f = frames[i % n]
        t0 = clock()
        cv2.remap(f, m1, m2, interp, dst=dst, borderMode=border, borderValue=0)
        t = clock() - t0
        if i >= warm:
            samples.append(t)
    samples.sort()
    print(json.dumps({"set": name, "calls": calls, "median_ns": samples[len(samples) // 2],
                      "threads": cv2.getNumThreads()}))


def remap_only(d, name, calls):
    """CALLS remaps of SET's frames and nothing else: the harness counts this process's instructions
    under callgrind with CALLS and with 0, and takes the difference."""
    cv2.setNumThreads(1)
    frames, _, mx, my, _, _ = load(d, name)
    dst = np.empty(mx.shape, np.uint8)
    for i in range(calls):
        remap(frames[i % len(frames)], mx, my, dst)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("check")
    c.add_argument("dir")
    t = sub.add_parser("time")
    t.add_argument("dir")
    t.add_argument("set")
    t.add_argument("calls", type=int)
    t.add_argument("--threads", type=int)
    r = sub.add_parser("remap")
    r.add_argument("dir")
    r.add_argument("set")
    r.add_argument("calls", type=int)
    a = p.parse_args()
    if a.cmd == "check":
        check(a.dir)
    elif a.cmd == "remap":
        remap_only(a.dir, a.set, a.calls)
    else:
        time_set(a.dir, a.set, a.calls, a.threads)


if __name__ == "__main__":
    main()
