#!/usr/bin/env python3
"""Physics-based reference B-mode frames of the convex probe pressed into a flat phantom.

An independent linear-acoustics simulation (pymust 0.1.9's SIMUS, a port of the MUST
toolbox), not the project's own B-mode model. It is run offline and its frames are committed
(`fixtures/simus/`); tests read the frames, they never run SIMUS.

Geometry (pymust's 2-D convex-array frame: x along the chord, z downwards, the centre of
curvature at (0, -h)): 128 elements on an arc of radius 50 mm spanning 48 deg, element j's
normal at angle `theta_j` from +z, linear in j (column j of a frame is element j's direction,
which is the core's `direction = +1`). The phantom is a half-plane of tissue whose surface
normal is tilted by the roll `phi`; the arc is pressed `d` into it (the lowest arc point,
at `theta = phi`, lies `d` below the surface). Element j is coupled when its face point lies
in the tissue: `cos(theta_j - phi) >= 1 - d / r`.

Per frame:
1. scatterers: uniform in the tissue part of a sector 6 deg wider than the field on each
   side, 8 per mm^2 (about three per resolution cell at 3.5 MHz: developed speckle),
   reflection coefficients N(0, 1);
2. SIMUS: a diverging wave (zero delays on the convex arc) transmitted by the coupled
   elements only (TX apodisation 0 elsewhere), attenuation 0.5 dB/cm/MHz; the RF of the
   uncoupled elements is zeroed (an element behind an air gap receives nothing);
3. optional ring-down: each uncoupled element's own pulse reverberates in its lens behind
   the air gap: echoes every `2 L / c_lens` (L = 0.6 mm, c_lens = 1000 m/s) with amplitude
   ratio 0.5 per round trip, the first at -6 dB of the reference level, added to that element's channel;
4. I/Q demodulation (`rf2iq`) and delay-and-sum (`dasmtx`, f-number from the element
   directivity, the transmit sub-aperture given by NaN delays) on a polar grid: one column
   per element direction, 512 samples from the face to 50 mm beyond it;
5. time-gain compensation of the two-way attenuation at the centre frequency, then log
   compression over a 55 dB dynamic range with one fixed gain for the whole set (the
   reference level is the 99.9th percentile of the envelope of a full-contact frame), so an
   air frame stays dark;
6. electronic noise: complex Gaussian noise in the I/Q channels at -75 dB of the reference,
   beamformed like the echoes (its TGC-amplified floor shows at depth).

Output: 8-bit greyscale PNG, 128 columns by 512 rows (row-major, the core's default), and a
`manifest.csv` with each frame's geometry and truth: the coupled columns, their midpoint and
the lowest arc point, in columns and degrees.

  tools/simus_frames.py OUTDIR [--set dev|check|all] [--jobs K]   (1-3 min per geometry)
  SIMUS_FC=5e6 SIMUS_DEPTH=0.07 SIMUS_DR=60 tools/simus_frames.py OUTDIR2 --set vary

The raw beamformed I/Q of each geometry is cached in OUTDIR/cache (not committed), so the
compression pass can be rerun cheaply.
"""

import argparse
import csv
import math
import os
import sys
from concurrent.futures import ProcessPoolExecutor

import numpy as np

N_EL = 128
RADIUS = 0.050
SPAN = math.radians(48.0)
ROWS = 512
DEPTH = float(os.environ.get("SIMUS_DEPTH", 0.050))
FC = float(os.environ.get("SIMUS_FC", 3.5e6))
BANDWIDTH = 75
ATTEN = 0.5  # dB/cm/MHz
DENSITY = float(os.environ.get("SIMUS_DENSITY", 8e6))  # scatterers per m^2
MARGIN = math.radians(6.0)
DR_DB = float(os.environ.get("SIMUS_DR", 55.0))
NOISE_DB = -75.0
LENS_L = 0.6e-3
LENS_C = 1000.0
RING_RATIO = 0.5
RING_BOUNCES = 10
RING_DB = -6.0  # first ring-down echo relative to the reference level

# (name, d mm, roll deg, seed)
DEV = [(f"dev_d{d}_r{r:+d}", float(d), float(r), 1000 + 10 * i + k)
       for i, d in enumerate([1, 2, 3, 4])
       for k, r in enumerate([-20, -10, 0, 10, 20])]
CHECK = [(f"check_d{d}_r{r:+d}", d, float(r), 5000 + 10 * i + k)
         for i, d in enumerate([1.5, 2.5, 3.5])
         for k, r in enumerate([-15, 5, 17])]
# robustness set: run with other imaging settings (SIMUS_FC, SIMUS_DEPTH, SIMUS_DR) into
# its own directory; it has its own reference frame, so its gain is set the same way
VARY = [(f"vary_d{d}_r{r:+d}", d, float(r), 7000 + k)
        for k, (d, r) in enumerate([(2.0, -12), (3.0, 8), (1.5, 18)])]
REFERENCE = ("ref_d4_r+0", 4.0, 0.0, 999)
AIR = [("air", 0.0, 0.0, 7)]


def param(fc=None):
    """A fresh pymust parameter set of the probe at centre frequency `fc` (default FC), sampled
    at 4 fc (SIMUS modifies the one it is given)."""
    import pymust
    fc = FC if fc is None else fc
    p = pymust.utils.Param()
    p.fc = fc
    p.Nelements = N_EL
    p.pitch = 2 * RADIUS * math.sin(SPAN / (2 * (N_EL - 1)))
    p.kerf = 0.03e-3
    p.width = p.pitch - p.kerf
    p.radius = RADIUS
    p.bandwidth = BANDWIDTH
    p.attenuation = ATTEN
    p.c = 1540.0
    p.fs = 4 * fc
    return p


def geometry():
    p = param()
    xe, ze, the, h = p.getElementPositions()
    return xe.ravel(), ze.ravel(), the.ravel(), float(np.ravel(h)[0])


def coupled_mask(d, roll):
    _, _, the, _ = geometry()
    return np.cos(the - roll) >= 1.0 - d / RADIUS


def grid():
    _, _, the, h = geometry()
    rho = RADIUS + (np.arange(ROWS) + 0.5) * DEPTH / ROWS
    rr, tt = np.meshgrid(rho, the, indexing="ij")  # ROWS x N_EL
    return rr * np.sin(tt), rr * np.cos(tt) - h, rr - RADIUS


def scatterers(d, roll, seed):
    rng = np.random.default_rng(seed)
    _, _, _, h = geometry()
    r0, r1 = RADIUS - d, RADIUS + DEPTH + 2e-3
    t0, t1 = -SPAN / 2 - MARGIN, SPAN / 2 + MARGIN
    area = 0.5 * (t1 - t0) * (r1 * r1 - r0 * r0)
    n = rng.poisson(DENSITY * area)
    rho = np.sqrt(rng.uniform(r0 * r0, r1 * r1, n))
    t = rng.uniform(t0, t1, n)
    # tissue: distance from the centre of curvature along the surface normal >= r - d
    inside = rho * np.cos(t - roll) >= RADIUS - d
    rho, t = rho[inside], t[inside]
    x = rho * np.sin(t)
    z = rho * np.cos(t) - h
    rc = rng.standard_normal(x.size)
    return x, z, rc


def ring_down(uncoupled, n_t, fc):
    """The lens ring-down of the `uncoupled` elements on their own channels: `n_t` samples at
    4 fc, echoes every 2 L / c_lens with ratio RING_RATIO per round trip (unit first echo)."""
    import pymust
    fs = 4 * fc
    pulse, tp = pymust.getpulse(param(fc), 2)  # finely sampled: resample at fs
    tp = np.asarray(tp).ravel()
    pulse = np.interp(np.arange(0.0, tp[-1], 1.0 / fs), tp, np.asarray(pulse).ravel())
    pulse /= np.max(np.abs(pulse))
    ring = np.zeros((n_t, uncoupled.size))
    for k in range(1, RING_BOUNCES + 1):
        i0 = int(round(k * 2 * LENS_L / LENS_C * fs))
        if i0 >= n_t:
            break
        i1 = min(n_t, i0 + pulse.size)
        ring[i0:i1, uncoupled] += RING_RATIO ** (k - 1) * pulse[: i1 - i0, None]
    return ring


def simulate(job):
    """SIMUS + beamforming of one geometry; returns (tissue IQ image, ring IQ image, noise IQ image)."""
    import pymust
    name, d_mm, roll_deg, seed, cache = job
    path = os.path.join(cache, name + ".npz")
    if os.path.exists(path):
        return name
    d, roll = d_mm * 1e-3, math.radians(roll_deg)
    coupled = coupled_mask(d, roll)
    x, z, rc = scatterers(d, roll, seed)

    n_t = int(math.ceil(2.2 * (DEPTH + 0.01) / 1540.0 * 4 * FC))
    if coupled.any():
        p = param()
        p.TXapodization = coupled.astype(float).reshape(1, -1)
        rf, _ = pymust.simus(x, z, rc, np.zeros((1, N_EL)), p)
        rf = np.asarray(rf, dtype=np.float64)
        rf[:, ~coupled] = 0.0
    else:
        rf = np.zeros((n_t, N_EL))
    n_t = max(rf.shape[0], n_t)
    if rf.shape[0] < n_t:
        rf = np.vstack([rf, np.zeros((n_t - rf.shape[0], N_EL))])

    # ring-down of the uncoupled elements (their own channel only)
    fs = 4 * FC
    ring = ring_down(~coupled, n_t, FC)

    iq_t = pymust.rf2iq(rf, fs, FC)
    iq_r = pymust.rf2iq(ring, fs, FC)
    rng = np.random.default_rng(seed + 7)
    noise = (rng.standard_normal(rf.shape) + 1j * rng.standard_normal(rf.shape)) / math.sqrt(2)

    gx, gz, _ = grid()
    delays = np.where(coupled, 0.0, np.nan).reshape(1, -1)
    if not coupled.any():
        delays = np.zeros((1, N_EL))  # air frame: beamform as if all had fired
    pb = param()
    pb.fnumber = None
    m = pymust.dasmtx(1j * np.array(iq_t.shape), gx, gz, delays, pb)
    das = lambda s: (m @ s.flatten(order="F")).reshape(gx.shape, order="F")
    np.savez_compressed(path, tissue=das(iq_t).astype(np.complex64), ring=das(iq_r).astype(np.complex64),
                        noise=das(noise).astype(np.complex64))
    return name


def tgc():
    _, _, depth = grid()
    # two-way attenuation at the centre frequency, dB
    return 10 ** (ATTEN * (FC / 1e6) * 2 * depth * 100 / 20)


def compress(env, ref):
    db = 20 * np.log10(np.maximum(env, 1e-30) / ref)
    return np.clip(np.round((db + DR_DB) / DR_DB * 255), 0, 255).astype(np.uint8)


def truth(d_mm, roll_deg):
    _, _, the, _ = geometry()
    c = np.flatnonzero(coupled_mask(d_mm * 1e-3, math.radians(roll_deg)))
    if c.size == 0:
        return None
    first, last = int(c[0]), int(c[-1])
    step = (the[-1] - the[0]) / (N_EL - 1)
    lowest = (math.radians(roll_deg) - the[0]) / step
    mid = 0.5 * (first + last)
    return dict(first=first, last=last, mid_col=mid, mid_deg=math.degrees(the[0] + mid * step),
                lowest_col=lowest, lowest_deg=roll_deg)


def write_png(path, img):
    from PIL import Image
    Image.fromarray(img, mode="L").save(path, optimize=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out")
    ap.add_argument("--set", choices=["dev", "check", "all", "vary"], default="all")
    ap.add_argument("--jobs", type=int, default=1)
    a = ap.parse_args()
    cache = os.path.join(a.out, "cache")
    os.makedirs(cache, exist_ok=True)
    geos = [REFERENCE] + AIR + (DEV if a.set in ("dev", "all") else []) + (CHECK if a.set in ("check", "all") else []) + (VARY if a.set == "vary" else [])
    jobs = [(n, dmm, r, s, cache) for n, dmm, r, s in geos]
    with ProcessPoolExecutor(max_workers=a.jobs) as ex:
        for name in ex.map(simulate, jobs):
            print("simulated", name, flush=True)

    g = tgc()
    ref_npz = np.load(os.path.join(cache, REFERENCE[0] + ".npz"))
    ref = float(np.percentile(np.abs(ref_npz["tissue"]) * g, 99.9))
    # one scale for the set: an element's ring-down and noise are the same in every frame,
    # so both are set on the air frame (every element uncoupled) and used for all
    air = np.load(os.path.join(cache, AIR[0][0] + ".npz"))
    ring_scale = ref * 10 ** (RING_DB / 20) / float(np.max(np.abs(air["ring"])))
    noise_scale = ref * 10 ** (NOISE_DB / 20) / float(np.sqrt(np.mean(np.abs(air["noise"]) ** 2)))
    rows = []
    for name, dmm, r, _ in geos[1:]:
        z = np.load(os.path.join(cache, name + ".npz"))
        t = truth(dmm, r) or {}
        for ring in (False, True):
            iq = z["tissue"] + noise_scale * z["noise"] + (ring_scale * z["ring"] if ring else 0)
            img = compress(np.abs(iq) * g, ref)
            fname = f"{name}{'_ring' if ring else ''}.png"
            write_png(os.path.join(a.out, fname), img)
            rows.append(dict(file=fname, d_mm=dmm, roll_deg=r, ring=int(ring), contact=int(bool(t)), **t))
    with open(os.path.join(a.out, "manifest.csv"), "w", newline="") as f:
        cols = ["file", "d_mm", "roll_deg", "ring", "contact", "first", "last", "mid_col", "mid_deg",
                "lowest_col", "lowest_deg"]
        w = csv.DictWriter(f, fieldnames=cols)
        w.writeheader()
        for row in rows:
            w.writerow(row)
    print(f"wrote {len(rows)} frames; reference level {ref:.4g}")


if __name__ == "__main__":
    sys.exit(main())
