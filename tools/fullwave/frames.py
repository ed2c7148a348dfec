#!/usr/bin/env python3
"""Full-wave B-mode reference frames of the convex probe pressed into a flat phantom: the
second physics family beside `tools/simus_frames.py`. Coupling comes out of the wave equation
(every element fires and records; the face meets tissue or air), not out of switching
elements off.

Solver: `pstd.py` (2-D k-space pseudospectral, first-order linear acoustics, staggered grid,
PML, float32 real FFTs), verified by `verify.py`.

Grid and time: dx = 0.125 mm (3.5 points per wavelength at 3.5 MHz in tissue), 512 (z) x 720 (x)
cells, PML 20 cells (alpha 2) on all four sides, dt = 0.25 dx / 1540 m/s = 20.29 ns, 3,430 steps
(69.6 us: the round trip to 50 mm beyond the face on the outermost receive element of the
deepest aperture, plus the pulse).

Geometry (centre of curvature at the origin, z down, x across): 128 elements on an arc of
radius r - L (r = 50 mm is the face, L = 1 mm the lens), element j at theta_j = -24 deg + j
48/127 deg (column j of a frame, j = 0 at the most negative angle: the convention of
fixtures/simus). The domain covers z = 40.5 ... 104.5 mm and x = -45 ... +45 mm: the sector to
50 mm beyond the face (rho = 100 mm) and the probe's backing above the arc.
Media (c m/s, rho kg/m^3, amplitude loss Np/m):
- probe interior rho < r - L: backing, 1540 / 1100, loss 1000 Np/m right behind the elements
  rising linearly to 4000 Np/m at 1 mm (absorbs the backward wave, and the wave that the ends
  of the array launch along the face: with a lossless backing it travelled along the lens and
  painted a V of false echoes over the top 20 mm of the probe-in-air frame);
- lens r - L <= rho < r (on the whole arc): 1540 / 1100 (Z = 1.69 MRayl), loss 1000 Np/m
  (8.7 dB/mm, silicone-like at 3.5 MHz; with 300 Np/m the lens carried tissue echoes sideways
  to elements 7 pitches beyond the edge of contact at -10 dB). The same sound speed as tissue, since sound-speed
  steps over-reflect at 3.5 points per wavelength in this scheme (see verify.py); a real
  silicone lens is slower;
- tissue: the half-plane x sin(phi) + z cos(phi) >= r - d outside the probe (the face displaces
  tissue: tissue = half-plane minus the probe's interior), phi = roll, d = press depth (the
  lowest arc point, at theta = phi, lies d below the undisturbed surface). 1540 m/s, density
  1000 (1 + 0.02 n) with n white Gaussian per cell (speckle from density fluctuations; no
  sound-speed fluctuations, for the same reason as the lens), loss 20.1 Np/m
  (0.5 dB/cm/MHz at 3.5 MHz, frequency independent);
- air: everything else, 343 m/s, 100 kg/m^3, 2000 Np/m (17 dB/mm). Lighter air diverges: the
  time-step limit of this scheme falls as sqrt(rho_air / rho_max), and the probe-in-air scene
  (lens 1100 kg/m^3 against air over the whole face) diverged within 300 steps at 80 kg/m^3 and
  CFL 0.3 (stable: 120 kg/m^3 at CFL 0.3, 80 kg/m^3 at CFL 0.25; chosen: 100 kg/m^3 at CFL 0.25,
  checked over 3,400 steps). The tissue/air reflection is then -0.956 in theory (measured by
  verify.py at 3.5 MHz; real air -0.9995), and the loss stops sound that leaks into an air wedge
  from travelling along it.
Transmit: every element at zero delay (one diverging wave from the arc): an additive pressure
source on the element arc (cells weighted by a 1-cell tent in radius), a Gaussian-modulated
sine at 3.5 MHz, 60 % -6 dB bandwidth (sigma 0.178 us), centred at t0 = 4 sigma.
Receive: every element records the pressure on its share of the arc (the cells whose angle
rounds to it, tent-weighted mean), every step.

Per scene, from the channel data (n_t x 128):
1. receive blanking: samples before t0 + 3 sigma (the transmit pulse on the elements
   themselves) are zeroed, with a 0.1 us raised-cosine edge;
2. receive band-pass 2-5 MHz (raised-cosine edges to 1 and 6 MHz, zero phase) and analytic
   signal per channel (without the band-pass, the Hilbert tail of the blanked transmit and the
   lens echo painted smooth lobes at depth on the air frame); delay-and-sum along the 128 radial lines (line j
   at theta_j), 512 samples from the face to 50 mm beyond it: delay = t0 + dt / 2 +
   (rho - (r - L)) / c (the diverging wave) + |pixel - element k| / c (lens and tissue share c),
   linear interpolation; receive aperture: the elements within an arc length of
   (rho - r) / (2 F) of the line, F = 1.75, at least 1.5 pitches (so one to three elements at
   the face, 72 at 50 mm), Hann weights across it; the beamformer knows nothing of coupling;
3. the same beamforming of white channel noise (one draw per scene), scaled at render time;
4. the energy truth: each element's tissue-echo energy, the sum of its squared band-passed
   channel data over t0 + 2 L / c + 4 us ... t0 + 2 L / c + 2 (50 mm) / c (echoes from 3.1 to 50 mm
   beyond the face: after the lens echo and its ring-down, which on the probe-in-air scene is
   -31 dB re the reference scene's coupled median from 4 us on, but -16 dB from 2 us on).
Raw channel data are cached in CACHE/<scene>.npz (default /tmp/fullwave/cache), the
beamformed I/Q in CACHE/<scene>_bf<version>.npz; rendering reads only the cache.

Rendering (every display from the same simulation): envelope |I/Q| of echoes + noise
(noise at -75 dB of the reference level), time-gain compensation of the two-way tissue
loss (exp(2 * 20.1 Np/m * depth)), then 8-bit log compression
  pixel = clip(round((20 log10(env / ref) + gain + DR) / DR * 255), 0, 255)
over dynamic ranges DR = 45, 55, 65 dB and gains -6, 0, +6 dB. `ref` is one fixed level for the
whole set: the 99.9th percentile of the compensated envelope of the full-contact frame
(`ref_d4.5_r+0`, all 128 elements coupled), so the air frames stay dark.

Truth in manifest.csv (one row per PNG):
- geometric: element j is coupled when cos(theta_j - roll) >= 1 - d / r; `first`, `last`,
  their midpoint `mid_col` / `mid_deg`; the lowest arc point `lowest_col` / `lowest_deg` = roll;
- energy: elements whose tissue-echo energy is within ENERGY_DB = 10 dB of the median over the
  geometrically coupled elements; `energy_first` / `energy_last` bound the contiguous run of
  such elements that contains the element nearest the lowest arc point, `energy_mid_col` its
  midpoint. `energy_db.csv`: every scene's 128 per-element energies, dB re that scene's
  coupled median (air scenes: re the reference scene's).

  tools/fullwave/frames.py OUTDIR [--cache DIR] [--only NAME ...] [--render-only]
"""

import argparse
import csv
import math
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import pstd  # noqa: E402

N_EL = 128
R = 50e-3
SPAN = math.radians(48.0)
LENS = 1.0e-3
THETA = -SPAN / 2 + np.arange(N_EL) * SPAN / (N_EL - 1)
STEP = SPAN / (N_EL - 1)
PITCH = 2 * (R - LENS) * math.sin(STEP / 2)
ROWS = 512
DEPTH = 50e-3
FC = 3.5e6
BW = 0.60
C = 1540.0
DX = 0.125e-3
DT = 0.25 * DX / C
NZ, NX = 512, 720
Z0, X0 = 40.5e-3, -45e-3
PML = 20
N_STEPS = 3430
TISSUE_LOSS = 0.5 * 3.5 / 8.686 * 100  # Np/m: 0.5 dB/cm/MHz at 3.5 MHz
SPECKLE = 0.02
AIR = dict(c=343.0, rho=100.0, alpha=2000.0)
LENS_RHO = 1100.0
BACKING_LOSS0, BACKING_LOSS, BACKING_RAMP = 1000.0, 4000.0, 1.0e-3
LENS_LOSS = 1000.0
FNUM = 1.75
BF_VERSION = 3
NOISE_DB = -75.0
DRS = (45, 55, 65)
GAINS = (-6, 0, 6)
ENERGY_DB = 10.0

SIG_T = 1 / (2 * math.pi * BW * FC / (2 * math.sqrt(2 * math.log(2))))
T0 = 4 * SIG_T

# (name, d mm, roll deg, seed); d < 0: the lowest arc point |d| above the surface
CONTACT = [(0.5, 0), (0.5, -15), (0.5, 18), (1.0, -20), (1.5, -8), (1.5, 15), (2.0, 0),
           (2.0, -17), (2.0, 20), (2.5, -12), (3.0, -20), (3.0, 16), (3.5, -15), (3.5, 0),
           (3.5, 19), (4.0, 14)]
REFERENCE = ("ref_d4.5_r+0", 4.5, 0.0, 99)
SCENES = ([REFERENCE]
          + [(f"fw_d{d:g}_r{r:+d}", float(d), float(r), 100 + i) for i, (d, r) in enumerate(CONTACT)][:1]
          + [("air", None, 0.0, 7), ("off_d-0.5_r+0", -0.5, 0.0, 8), ("off_d-0.25_r+10", -0.25, 10.0, 9)]
          + [(f"fw_d{d:g}_r{r:+d}", float(d), float(r), 100 + i) for i, (d, r) in enumerate(CONTACT)][1:])


def grid():
    z = Z0 + np.arange(NZ) * DX
    x = X0 + np.arange(NX) * DX
    return np.meshgrid(z, x, indexing="ij")


def medium(d_mm, roll_deg, seed):
    zz, xx = grid()
    rho_p = np.hypot(zz, xx)
    c = np.full(zz.shape, AIR["c"])
    rho = np.full(zz.shape, AIR["rho"])
    alpha = np.full(zz.shape, AIR["alpha"])
    if d_mm is not None:
        phi = math.radians(roll_deg)
        tissue = (xx * math.sin(phi) + zz * math.cos(phi) >= R - d_mm * 1e-3) & (rho_p >= R)
        rng = np.random.default_rng(seed)
        c[tissue] = C
        rho[tissue] = 1000.0 * (1 + SPECKLE * rng.standard_normal(int(tissue.sum())))
        alpha[tissue] = TISSUE_LOSS
    probe = rho_p < R
    c[probe] = C
    rho[probe] = LENS_RHO
    behind = np.clip((R - LENS - rho_p) / BACKING_RAMP, 0, 1)
    backing = BACKING_LOSS0 + (BACKING_LOSS - BACKING_LOSS0) * behind
    alpha[probe] = np.where(rho_p >= R - LENS, LENS_LOSS, backing)[probe]
    return c, rho, alpha


def elements():
    """Tent-weighted arc cells: (iz, ix, element index, weight)."""
    zz, xx = grid()
    rho_p = np.hypot(zz, xx)
    th = np.arctan2(xx, zz)
    w = np.clip(1 - np.abs(rho_p - (R - LENS)) / DX, 0, None)
    el = np.round((th + SPAN / 2) / STEP).astype(int)
    sel = (w > 0) & (el >= 0) & (el < N_EL)
    iz, ix = np.nonzero(sel)
    return iz, ix, el[sel], w[sel]


def pulse():
    t = np.arange(N_STEPS) * DT
    return np.exp(-0.5 * ((t - T0) / SIG_T) ** 2) * np.sin(2 * math.pi * FC * (t - T0))


def simulate(name, d_mm, roll_deg, seed, cache):
    path = os.path.join(cache, name + ".npz")
    if os.path.exists(path):
        return None
    t_start = time.perf_counter()
    c, rho, alpha = medium(d_mm, roll_deg, seed)
    sim = pstd.Solver(c, rho, alpha, DX, DT, pml=PML, c_ref=C)
    iz, ix, el, w = elements()
    pattern = np.zeros((NZ, NX), np.float32)
    pattern[iz, ix] = w
    rec = sim.run(N_STEPS, pattern, pulse(), (iz, ix))
    # element signals: weighted mean over each element's cells
    M = np.zeros((len(el), N_EL), np.float32)
    M[np.arange(len(el)), el] = w
    M /= M.sum(axis=0, keepdims=True)
    ch = rec @ M  # n_t x 128
    secs = time.perf_counter() - t_start
    np.savez_compressed(path, channels=ch.astype(np.float32), secs=secs)
    return secs


def beamformed(name, seed, cache):
    """Beamformed I/Q, noise I/Q and per-element energy of a simulated scene (cached)."""
    path = os.path.join(cache, f"{name}_bf{BF_VERSION}.npz")
    if not os.path.exists(path):
        z = np.load(os.path.join(cache, name + ".npz"))
        iq, noise, energy = beamform(z["channels"], seed)
        np.savez_compressed(path, iq=iq, noise=noise, energy=energy, secs=float(z["secs"]))
    return np.load(path)


def blank(ch):
    t = (np.arange(ch.shape[0]) + 1) * DT
    tb = T0 + 3 * SIG_T
    ramp = np.clip((t - tb) / 0.1e-6, 0, 1)
    return ch * (0.5 - 0.5 * np.cos(math.pi * ramp))[:, None]


def das(sig):
    """Delay-and-sum of the analytic channel data sig (n_t x 128) on the polar grid."""
    rho = R + (np.arange(ROWS) + 0.5) * DEPTH / ROWS
    out = np.zeros((ROWS, N_EL), np.complex64)
    ex, ez = (R - LENS) * np.sin(THETA), (R - LENS) * np.cos(THETA)
    n_t = sig.shape[0]
    flat = sig.T.ravel()  # element-major
    for j in range(N_EL):
        px, pz = rho * math.sin(THETA[j]), rho * math.cos(THETA[j])
        half = np.maximum((rho - R) / (2 * FNUM), 1.5 * PITCH)  # arc half-width of the aperture
        arc = (R - LENS) * np.abs(THETA - THETA[j])
        inside = arc[None, :] <= half[:, None]
        apod = np.where(inside, 0.5 + 0.5 * np.cos(math.pi * arc[None, :] / half[:, None]), 0.0)
        dist = np.hypot(px[:, None] - ex[None, :], pz[:, None] - ez[None, :])
        t = T0 + DT / 2 + (rho[:, None] - (R - LENS)) / C + dist / C
        s = t / DT - 1.0  # sample n holds p(t_n+1)
        i0 = np.floor(s).astype(int)
        f = (s - i0).astype(np.float32)
        ok = (i0 >= 0) & (i0 + 1 < n_t) & inside
        i0 = np.where(ok, i0, 0)
        base = np.arange(N_EL)[None, :] * n_t
        v = (1 - f) * flat[base + i0] + f * flat[base + i0 + 1]
        out[:, j] = np.sum(np.where(ok, apod * v, 0), axis=1)
    return out


def energy_window():
    return T0 + 2 * LENS / C + 4e-6, T0 + 2 * LENS / C + 2 * DEPTH / C


def analytic(x):
    """Receive band-pass (zero phase, raised-cosine edges: 0 below 1 MHz, 1 from 2 to 5 MHz,
    0 above 6 MHz) and analytic signal, both with zero padding to twice the record."""
    n = x.shape[0]
    f = np.fft.fftfreq(2 * n, DT)
    af = np.abs(f)
    w = np.where(af < 2e6, 0.5 - 0.5 * np.cos(math.pi * np.clip((af - 1e6) / 1e6, 0, 1)),
                 0.5 + 0.5 * np.cos(math.pi * np.clip((af - 5e6) / 1e6, 0, 1)))
    w = w * (1 + np.sign(f))  # one-sided: the analytic signal
    X = np.fft.fft(x, 2 * n, axis=0)
    return np.fft.ifft(X * w[:, None], axis=0)[:n].astype(np.complex64)


def beamform(ch, seed):
    chb = blank(ch.astype(np.float64))
    iq = das(analytic(chb))
    rng = np.random.default_rng(seed + 1000)
    nz = rng.standard_normal(ch.shape)
    noise = das(analytic(nz))
    t = (np.arange(ch.shape[0]) + 1) * DT
    a, b = energy_window()
    win = (t >= a) & (t <= b)
    energy = np.sum(analytic(chb).real[win].astype(np.float64) ** 2, axis=0)
    return iq, noise, energy


def coupled_mask(d_mm, roll_deg):
    if d_mm is None or d_mm <= 0:
        return np.zeros(N_EL, bool)
    return np.cos(THETA - math.radians(roll_deg)) >= 1 - d_mm * 1e-3 / R


def truth(d_mm, roll_deg, energy, ref_median):
    cm = coupled_mask(d_mm, roll_deg)
    med = float(np.median(energy[cm])) if cm.any() else ref_median
    e_db = 10 * np.log10(np.maximum(energy, 1e-300) / med)
    if not cm.any():
        return {}, e_db
    c = np.flatnonzero(cm)
    first, last = int(c[0]), int(c[-1])
    mid = 0.5 * (first + last)
    lowest = (math.radians(roll_deg) + SPAN / 2) / STEP
    row = dict(first=first, last=last, mid_col=mid, mid_deg=math.degrees(THETA[0] + mid * STEP),
               lowest_col=lowest, lowest_deg=roll_deg)
    hot = e_db >= -ENERGY_DB
    k = int(np.clip(round(lowest), 0, N_EL - 1))
    if not hot[k]:  # the coupled element nearest the lowest point that is hot
        cand = np.flatnonzero(hot & cm)
        k = int(cand[np.argmin(np.abs(cand - lowest))]) if cand.size else -1
    if k >= 0:
        lo = k
        while lo > 0 and hot[lo - 1]:
            lo -= 1
        hi = k
        while hi < N_EL - 1 and hot[hi + 1]:
            hi += 1
        row.update(energy_first=lo, energy_last=hi, energy_mid_col=0.5 * (lo + hi))
    return row, e_db


def tgc():
    depth = (np.arange(ROWS) + 0.5) * DEPTH / ROWS
    return np.exp(2 * TISSUE_LOSS * depth)[:, None]


def write_png(path, img):
    from PIL import Image
    Image.fromarray(img, mode="L").save(path, optimize=True)


def render(out, cache):
    g = tgc()
    seeds = {s[0]: s[3] for s in SCENES}
    ref_z = beamformed(REFERENCE[0], REFERENCE[3], cache)
    ref = float(np.percentile(np.abs(ref_z["iq"]) * g, 99.9))
    ref_median = float(np.median(ref_z["energy"][coupled_mask(REFERENCE[1], REFERENCE[2])]))
    air_z = beamformed("air", seeds["air"], cache)
    noise_scale = ref * 10 ** (NOISE_DB / 20) / float(np.sqrt(np.mean(np.abs(air_z["noise"]) ** 2)))
    rows, erows, costs, summary = [], [], [], []
    for name, d_mm, roll, _ in SCENES:
        path = os.path.join(cache, name + ".npz")
        if not os.path.exists(path):
            print("not simulated:", name)
            continue
        z = beamformed(name, seeds[name], cache)
        costs.append((name, float(z["secs"])))
        t, e_db = truth(d_mm, roll, z["energy"], ref_median)
        erows.append([name] + [f"{v:.2f}" for v in e_db])
        env = np.abs(z["iq"] + noise_scale * z["noise"]) * g
        db = 20 * np.log10(np.maximum(env, 1e-30) / ref)
        summary.append((name, d_mm, roll, t, e_db, db))
        for dr in DRS:
            for gain in GAINS:
                img = np.clip(np.round((db + gain + dr) / dr * 255), 0, 255).astype(np.uint8)
                fname = f"{name}_dr{dr}_g{gain:+d}.png"
                write_png(os.path.join(out, fname), img)
                rows.append(dict(file=fname, scene=name, d_mm="" if d_mm is None else d_mm, roll_deg=roll,
                                 contact=int(bool(t)), dr_db=dr, gain_db=gain, **t))
    cols = ["file", "scene", "d_mm", "roll_deg", "contact", "dr_db", "gain_db", "first", "last", "mid_col",
            "mid_deg", "lowest_col", "lowest_deg", "energy_first", "energy_last", "energy_mid_col"]
    with open(os.path.join(out, "manifest.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=cols)
        w.writeheader()
        for row in rows:
            w.writerow({k: (f"{v:.4f}" if isinstance(v, float) and k not in ("d_mm", "roll_deg") else v)
                        for k, v in row.items()})
    with open(os.path.join(out, "energy_db.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["scene"] + [f"e{j}" for j in range(N_EL)])
        w.writerows(erows)
    print(f"wrote {len(rows)} frames of {len(erows)} scenes; reference level {ref:.4g}")
    for name, secs in costs:
        print(f"  {name}: {secs:.1f} s")
    report(summary)


def report(summary):
    """What a localiser sees: the energy ramp at the geometric edges of contact, the energy span
    against the geometric one, and how bright coupled and uncoupled lines render."""
    print("per-element tissue-echo energy at the geometric edges, dB re the coupled median")
    print("  (offsets: -2, -1 = air elements outside the edge; 0, +1 = coupled edge elements)")
    ramp = {k: [] for k in (-6, -5, -4, -3, -2, -1, 0, 1, 2, 3)}
    img_ramp = {k: [] for k in ramp}
    d_first, d_last = [], []
    far_air, gaps = [], []
    rows_mm = slice(int(2e-3 / DEPTH * ROWS), int(20e-3 / DEPTH * ROWS))  # 2-20 mm below the face
    bright = {}
    for name, d_mm, roll, t, e_db, db in summary:
        if not t:
            line_db = np.median(db[rows_mm], axis=0)
            print(f"  {name}: no coupling; energy {np.median(e_db):+.1f} dB re the reference's coupled median, "
                  f"echo level (2-20 mm, median over lines) {np.median(line_db):+.1f} dB re the reference level")
            continue
        first, last = t["first"], t["last"]
        edges = []
        if first > 0:
            edges.append((first, -1))
        if last < N_EL - 1:
            edges.append((last, +1))
        line_db = np.median(db[rows_mm], axis=0)
        for col, out_dir in edges:
            for k in ramp:
                j = col - out_dir * k if k >= 0 else col + out_dir * (-k)
                if 0 <= j < N_EL:
                    ramp[k].append(e_db[j])
                    img_ramp[k].append(line_db[j])
        if first > 0 and "energy_first" in t:
            d_first.append(t["energy_first"] - first)
        if last < N_EL - 1 and "energy_last" in t:
            d_last.append(last - t["energy_last"])
        cm = coupled_mask(d_mm, roll)
        dist = np.array([min(abs(j - first), abs(j - last)) for j in range(N_EL)])
        air_far = (~cm) & (dist >= 5)
        if air_far.any():
            far_air.append(np.median(e_db[air_far]))
        ef, el_ = t.get("energy_first"), t.get("energy_last")
        gaps.append((name, first, last, ef, el_))
        line_db = np.median(db[rows_mm], axis=0)
        inner = cm & (dist >= 3)
        for key, sel in (("coupled", inner), ("air", air_far)):
            if sel.any():
                bright.setdefault(key, []).extend(line_db[sel].tolist())
        print(f"  {name}: geometric {first}-{last}, energy {ef}-{el_}; edge elements "
              + ", ".join(f"{e_db[c]:+.1f}/{e_db[c + o]:+.1f}" for c, o in
                          [(c, (-1 if o < 0 else 1)) for c, o in edges]) + " (edge / its air neighbour)")
    for k in sorted(ramp):
        v = np.array(ramp[k])
        if v.size:
            w = np.array(img_ramp[k])
            print(f"  offset {k:+d}: energy median {np.median(v):+.1f} dB, range {v.min():+.1f} .. {v.max():+.1f} dB; "
                  f"line echo 2-20 mm median {np.median(w):+.1f} dB re the reference level ({v.size} edges)")
    if far_air:
        print(f"  air elements >= 5 from the edge: median over scenes {np.median(far_air):+.1f} dB "
              f"(range {min(far_air):+.1f} .. {max(far_air):+.1f})")
    if d_first or d_last:
        v = np.array(d_first + d_last)
        print(f"  energy span against the geometric span at the edges inside the array: energy_first - first "
              f"{d_first}, last - energy_last {d_last}; mean {v.mean():+.2f} elements (negative = the energy span "
              f"is wider)")
    d = [(ef - f, l - el_) for _, f, l, ef, el_ in gaps if ef is not None]
    if d:
        d = np.array(d)
        print(f"  energy span against the geometric span (elements; positive = the energy span is narrower, "
              f"edges at the array ends included): energy_first - first mean {d[:, 0].mean():+.2f} "
              f"(range {d[:, 0].min():+d}..{d[:, 0].max():+d}), last - energy_last mean {d[:, 1].mean():+.2f} "
              f"(range {d[:, 1].min():+d}..{d[:, 1].max():+d})")
    for key, v in bright.items():
        v = np.array(v)
        print(f"  {key} lines, median echo 2-20 mm below the face: {np.median(v):+.1f} dB re the reference level "
              f"(10th percentile {np.percentile(v, 10):+.1f}, 90th {np.percentile(v, 90):+.1f})")
        for dr in DRS:
            for gain in (GAINS[0], GAINS[-1]):
                px = np.clip((np.median(v) + gain + dr) / dr * 255, 0, 255)
                print(f"    at DR {dr} dB, gain {gain:+d} dB: median pixel {px:.0f}")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out")
    ap.add_argument("--cache", default="/tmp/fullwave/cache")
    ap.add_argument("--only", nargs="*")
    ap.add_argument("--render-only", action="store_true")
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    os.makedirs(a.cache, exist_ok=True)
    if not a.render_only:
        for name, d_mm, roll, seed in SCENES:
            if a.only and name not in a.only:
                continue
            secs = simulate(name, d_mm, roll, seed, a.cache)
            print(f"simulated {name}" + ("" if secs is None else f" in {secs:.1f} s"), flush=True)
    if a.only:
        return 0
    render(a.out, a.cache)
    return 0


if __name__ == "__main__":
    sys.exit(main())
