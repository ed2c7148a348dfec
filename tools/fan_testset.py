#!/usr/bin/env python3
"""Scan-converted (fan) test set: physics-based scan-line frames drawn as PLUS draws a fan.

Input: the SIMUS scan-line frames of `fixtures/simus/` (128 lines of 512 samples, 8-bit, log
compressed over 55 dB; see that folder's README). Output (`fixtures/fan/` by default):

* `<geometry>.xml`: a PLUS device-set configuration whose one `ScanConversion` element
  (`TransducerGeometry="CURVILINEAR"`, vtkPlusUsScanConvertCurvilinear's keys) describes the
  geometry, `TransducerCenterPixel` in PLUS's own convention;
* `<geometry>_<set>_<k>.png`: 8-bit greyscale fan images, one image set (a sequence of frames
  of one probe position sweep at one display setting) per `<geometry>_<set>`;
* `manifest.csv`: one row per image set: its files, the source frames, the display gain and
  edge taper, and the geometry's truth in contactus's convention (apex = centre of
  curvature, pixel centres at integers; radii mm; angles deg, positive towards larger
  columns).

Scan conversion (independent of images/src/fan.rs; this is PLUS's convention as its
configuration describes it): output pixel `(col, row)` lies at

    x = (col + 0.5 - cx) sx            z = RadiusStartMm + (row - cy) sy      (mm)
    r = hypot(x, z)                    theta = atan2(x, z)                    (from straight down)

with `(cx, cy)` = `TransducerCenterPixel` and `(sx, sy)` = `OutputImageSpacingMmPerPixel`.
Input line `j` of `N` is at `ThetaStartDeg + j (ThetaStopDeg - ThetaStartDeg) / (N - 1)`;
input sample `m` of `M` at `RadiusStartMm + m (RadiusStopMm - RadiusStartMm) / M` (PLUS
spaces them `1/M` of the depth apart, the last one step short of `RadiusStopMm`). A pixel
whose (line, sample) coordinate lies within `[0, N - 1] x [0, M - 1]` takes the bilinear
interpolation of the four neighbouring input samples (`scipy.ndimage.map_coordinates`,
order 1); every other pixel is 0. So the apex (centre of curvature) in pixel-centre
coordinates is `(cx - 0.5, cy - RadiusStartMm / sy)`.

Display settings, applied to the log-compressed scan lines before conversion (8-bit levels
are dB x 255 / 55): the gain shifts every non-zero sample by `gain_db x 255 / 55` levels
(clipped to 0 ..= 255; what falls below 1 is 0, so low gain darkens the fan's dim parts to
zero); the edge taper lowers the outermost 16 lines by up to `taper_db` at the edge, linearly
in dB (the truncated aperture and element directivity dim a real fan's side edges); the
depth loss lowers the samples linearly in dB from 0 at the face to `depth_db` at the last
sample (time-gain compensation set short of the attenuation). Partial contact
comes from the SIMUS frames themselves: their uncoupled lines are dark (zero), and each set
sweeps the roll so that different frames light different parts of the fan; only the union
over a set covers it all.

    /tmp/simus-venv/bin/python tools/fan_testset.py [--out fixtures/fan] [--simus fixtures/simus]

Deterministic: no random numbers; the same inputs give the same bytes.
"""

import argparse
import csv
import math
import os

import numpy as np
from PIL import Image
from scipy.ndimage import map_coordinates

DR_DB = 55.0  # dynamic range of the SIMUS frames' log compression
TAPER_LINES = 16

# name, spacing (sx, sy) mm/px, radius start/stop mm, theta start/stop deg,
# apex (column, row) in pixel-centre coordinates, image width, height.
GEOMETRIES = [
    # the paper's probe face (50 mm radius), 100 mm deep, coarse pixels
    ("g1", (0.3, 0.3), 50.0, 150.0, -24.0, 24.0, (214.5, -142.0), 430, 360),
    # a wide 60 deg fan, small radius
    ("g2", (0.2, 0.2), 30.0, 90.0, -30.0, 30.0, (236.0, -118.0), 472, 340),
    # a fine-pixel small fan, asymmetric
    ("g3", (0.1, 0.1), 20.0, 50.0, -18.0, 26.0, (152.5, -176.0), 380, 330),
    # asymmetric 60 deg, mid spacing
    ("g4", (0.25, 0.25), 30.0, 110.0, -35.0, 25.0, (262.0, -90.0), 456, 350),
    # anisotropic pixels, apex off centre
    ("g5", (0.15, 0.2), 25.0, 75.0, -28.0, 28.0, (247.0, -96.0), 490, 290),
    # strongly asymmetric 45 deg, large radius
    ("g6", (0.3, 0.3), 60.0, 130.0, -15.0, 30.0, (110.5, -160.0), 340, 280),
]

# Image sets: (name, gain dB, edge taper dB, source frames). Each set's frames together light
# every line; each frame alone lights only part of the fan.
SETS = {
    "sweep": [
        ("d2_r-20", "dev_d2_r-20.png"),
        ("d2_r+0", "dev_d2_r+0.png"),
        ("d2_r+20", "dev_d2_r+20.png"),
    ],
    "light": [
        ("d1.5_r-15", "check_d1.5_r-15.png"),
        ("d1.5_r+5", "check_d1.5_r+5.png"),
        ("d1.5_r+17", "check_d1.5_r+17.png"),
    ],
    "dark": [
        ("d1_r-20", "dev_d1_r-20.png"),
        ("d1_r-10", "dev_d1_r-10.png"),
        ("d1_r+0", "dev_d1_r+0.png"),
        ("d1_r+10", "dev_d1_r+10.png"),
        ("d1_r+20", "dev_d1_r+20.png"),
    ],
}
# Per geometry: (set name, gain dB, edge taper dB, depth loss dB).
PLAN = {
    "g1": [("sweep", 0.0, 0.0, 0.0), ("light", -9.0, 24.0, 6.0)],
    "g2": [("sweep", 3.0, 0.0, 0.0), ("light", -9.0, 12.0, 6.0), ("dark", -9.0, 24.0, 9.0)],
    "g3": [("sweep", 0.0, 0.0, 0.0), ("light", -6.0, 18.0, 6.0)],
    "g4": [("sweep", -3.0, 6.0, 3.0), ("light", -9.0, 24.0, 6.0), ("dark", -6.0, 12.0, 9.0)],
    "g5": [("sweep", 6.0, 0.0, 0.0), ("light", -9.0, 24.0, 9.0)],
    "g6": [("sweep", 0.0, 0.0, 0.0), ("light", -9.0, 12.0, 6.0), ("dark", -9.0, 24.0, 6.0)],
}


def plus_centre(g):
    """TransducerCenterPixel of a geometry: PLUS's (cx, cy) from the apex."""
    _, (sx, sy), r0, _, _, _, (ax, ay), _, _ = g
    return ax + 0.5, ay + r0 / sy


def display(lines, gain_db, taper_db, depth_db):
    """Gain, edge taper and depth loss on 8-bit log-compressed lines (M x N); zeros stay zero."""
    v = lines.astype(np.float64)
    m, n = v.shape
    j = np.arange(n, dtype=np.float64)
    edge = np.minimum(j, n - 1 - j)
    taper = taper_db * np.clip(1.0 - edge / TAPER_LINES, 0.0, 1.0)
    depth = depth_db * np.arange(m, dtype=np.float64) / (m - 1)
    shift = (gain_db - taper[None, :] - depth[:, None]) * 255.0 / DR_DB
    out = np.where(v > 0, v + shift, 0.0)
    return np.clip(np.round(out), 0, 255).astype(np.uint8)


def convert(lines, g):
    """PLUS-convention bilinear scan conversion of M x N lines into the geometry's image."""
    _, (sx, sy), r0, r1, t0, t1, _, w, h = g
    cx, cy = plus_centre(g)
    m_count, n_count = lines.shape
    col, row = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    x = (col + 0.5 - cx) * sx
    z = r0 + (row - cy) * sy
    r = np.hypot(x, z)
    theta = np.degrees(np.arctan2(x, z))
    jj = (theta - t0) / (t1 - t0) * (n_count - 1)
    mm = (r - r0) / ((r1 - r0) / m_count)
    inside = (jj >= 0) & (jj <= n_count - 1) & (mm >= 0) & (mm <= m_count - 1) & (z > 0)
    vals = map_coordinates(lines.astype(np.float64), [mm, jj], order=1, mode="nearest")
    img = np.where(inside, vals, 0.0)
    return np.clip(np.round(img), 0, 255).astype(np.uint8)


def plus_xml(g):
    name, (sx, sy), r0, r1, t0, t1, _, w, h = g
    cx, cy = plus_centre(g)
    return f"""<?xml version="1.0" encoding="utf-8"?>
<!-- Made by tools/fan_testset.py: fan geometry {name} of the contactus fan test set. -->
<PlusConfiguration version="2.1">
  <DataCollection StartupDelaySec="1.0">
    <DeviceSet Name="contactus fan test set {name}" Description="Scan-converted SIMUS frames" />
    <Device Id="VideoDevice" Type="SavedDataSource" SequenceFile="{name}.igs.mha" UseData="IMAGE">
      <DataSources>
        <DataSource Type="Video" Id="Video" PortUsImageOrientation="MF" />
      </DataSources>
      <OutputChannels>
        <OutputChannel Id="VideoStream" VideoDataSourceId="Video">
          <RfProcessing>
            <ScanConversion
              TransducerName="contactus-convex-{name}"
              TransducerGeometry="CURVILINEAR"
              RadiusStartMm="{r0:g}"
              RadiusStopMm="{r1:g}"
              ThetaStartDeg="{t0:g}"
              ThetaStopDeg="{t1:g}"
              OutputImageSizePixel="{w} {h}"
              TransducerCenterPixel="{cx:.6f} {cy:.6f}"
              OutputImageSpacingMmPerPixel="{sx:g} {sy:g}" />
          </RfProcessing>
        </OutputChannel>
      </OutputChannels>
    </Device>
  </DataCollection>
</PlusConfiguration>
"""


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=os.path.join(here, "..", "fixtures", "fan"))
    ap.add_argument("--simus", default=os.path.join(here, "..", "fixtures", "simus"))
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    rows = []
    for g in GEOMETRIES:
        name, (sx, sy), r0, r1, t0, t1, (ax, ay), w, h = g
        with open(os.path.join(a.out, f"{name}.xml"), "w", encoding="utf-8") as f:
            f.write(plus_xml(g))
        for set_name, gain, taper, depth in PLAN[name]:
            files, sources = [], []
            union = np.zeros((h, w), dtype=bool)
            for k, (tag, src) in enumerate(SETS[set_name]):
                lines = np.asarray(Image.open(os.path.join(a.simus, src)))
                img = convert(display(lines, gain, taper, depth), g)
                union |= img > 0
                fn = f"{name}_{set_name}_{k}.png"
                Image.fromarray(img).save(os.path.join(a.out, fn), optimize=True)
                files.append(fn)
                sources.append(src)
            cx, cy = plus_centre(g)
            rows.append({
                "set": f"{name}_{set_name}",
                "files": ";".join(files),
                "sources": ";".join(sources),
                "plus": f"{name}.xml",
                "gain_db": gain,
                "taper_db": taper,
                "depth_db": depth,
                "apex_x": ax,
                "apex_y": ay,
                "sx": sx,
                "sy": sy,
                "radius_start_mm": r0,
                "radius_stop_mm": r1,
                "theta_start_deg": t0,
                "theta_stop_deg": t1,
                "width": w,
                "height": h,
                "plus_center_x": round(cx, 6),
                "plus_center_y": round(cy, 6),
                "union_lit": round(float(union.mean()), 4),
            })
            print(f"{name}_{set_name}: {w}x{h}, gain {gain:+} dB, taper {taper} dB, depth {depth} dB, "
                  f"apex ({ax}, {ay}), lit {union.mean():.3f}")
    with open(os.path.join(a.out, "manifest.csv"), "w", newline="", encoding="utf-8") as f:
        wr = csv.DictWriter(f, fieldnames=list(rows[0]))
        wr.writeheader()
        wr.writerows(rows)


if __name__ == "__main__":
    main()
