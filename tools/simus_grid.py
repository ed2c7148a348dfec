#!/usr/bin/env python3
"""Reference grid of physics-based B-mode frames over the display settings a lab uses.

The same probe, simulator and beamformer as `tools/simus_frames.py` (pymust 0.1.9's SIMUS,
`rf2iq`, `dasmtx` on a polar grid of one column per element direction, 512 rows from the face
to 50 mm beyond it), with layered tissue and four transmit frequencies. One SIMUS run ("RF")
per geometry + tissue + frequency; every display setting (dynamic range, gain, TGC curve,
ring-down on/off) is rendered from the cached beamformed I/Q of that run, never re-simulated.
The physics, every choice and the dev/check split are described in
`fixtures/simus-grid/README.md`, which this script writes together with the frames and
`manifest.csv`.

  tools/simus_grid.py OUTDIR [--set dev|check|all] [--cache DIR]

The beamformed I/Q of each RF is cached in DIR (default /tmp/simus-grid/cache, outside the
repository); a second run only re-renders. Delete the cache after changing the physics.
"""

import argparse
import csv
import math
import os
import sys
import time
from collections import Counter, OrderedDict

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import simus_frames as sf  # noqa: E402  (probe geometry, polar grid, truth, PNG writer)

N_EL, RADIUS, SPAN, ROWS, DEPTH = sf.N_EL, sf.RADIUS, sf.SPAN, sf.ROWS, 0.050
sf.DEPTH = DEPTH  # simus_frames reads SIMUS_DEPTH from the environment: this grid is always 50 mm
BANDWIDTH = sf.BANDWIDTH      # percent, as in simus_frames
ATTEN = sf.ATTEN              # dB/cm/MHz
DENSITY = 8e6                 # scatterers per m^2 in muscle and fat (as in simus_frames)
BAND_DENSITY = 4 * DENSITY    # skin line, fascia and occluder: denser, so the line is continuous
MARGIN = sf.MARGIN
NOISE_DB = sf.NOISE_DB        # electronic noise, relative to the reference level
LENS_L, LENS_C = sf.LENS_L, sf.LENS_C
RING_RATIO, RING_BOUNCES, RING_DB = sf.RING_RATIO, sf.RING_BOUNCES, sf.RING_DB

SKIN_DB = 8.0                 # skin line backscatter relative to muscle (intensity)
FASCIA_MM = 0.3
OCC_DB = 20.0                 # occluder backscatter relative to muscle (intensity)
OCC_THICK_MM = 0.5
REF_D_MM = 4.5                # full contact: 50 (1 - cos 24 deg) = 4.32 mm

# display axes: (dev values, check values); check uses every value
FREQS = {"dev": [2.5, 3.5, 6.0], "check": [2.5, 3.5, 5.0, 6.0]}
DRS = {"dev": [40, 60, 80], "check": [40, 50, 60, 70, 80]}
GAINS = {"dev": [-9, -3, 0, 6, 9], "check": [-9, -6, -3, 0, 3, 6, 9]}
TGCS = {"dev": ["flat", "linear"], "check": ["flat", "linear", "knee"]}
N_RF = {"dev": 15, "check": 16}
SEED0 = {"dev": 20000, "check": 30000}
K = 8                         # display settings per RF (and per air RF)
LIMIT = {}  # --n-dev/--n-check: use only the first RFs of a split (the draws stay the same)
ROUND = {"dev": 2}  # dev RFs per frequency simulated before the check RFs
KNEE_DIP_DB, KNEE_DIP_MM, KNEE_MM = -9.0, 10.0, 30.0


# --------------------------------------------------------------------------- scenes

def lhs(rng, n, lo, hi):
    """Latin-hypercube draw of n values in [lo, hi): one per stratum, shuffled."""
    return lo + (hi - lo) * (rng.permutation(n) + rng.uniform(0, 1, n)) / n


def scenes(split):
    """The RFs of a split: geometry and tissue drawn from seeded generators."""
    n = N_RF[split]
    rng = np.random.default_rng(SEED0[split])
    ds = lhs(rng, n, 0.5, 4.0)
    rolls = lhs(rng, n, -20.0, 20.0)
    out = []
    for i in range(n):
        seed = SEED0[split] + 1 + i
        r = np.random.default_rng(seed)
        fc = FREQS[split][i % len(FREQS[split])]
        s = OrderedDict(split=split, rf=f"{split[0]}{i + 1:02d}", fc_mhz=fc, seed=seed,
                        d_mm=round(float(ds[i]), 2), roll_deg=round(float(rolls[i]), 1))
        s["skin_mm"] = round(float(r.uniform(0.3, 0.5)), 2)
        s["fat_mm"] = round(float(r.uniform(1.0, 6.0)), 2)
        s["fat_db"] = round(float(r.uniform(-15.0, 0.0)), 1)
        s["fascia_db"] = round(float(r.uniform(6.0, 12.0)), 1)
        vessels = []
        for _ in range(int(r.integers(0, 3))):
            vessels.append((round(float(r.uniform(-20, 20)), 1), round(float(r.uniform(8, 35)), 1),
                            round(float(r.uniform(2, 6)), 1)))
        s["vessels"] = vessels
        # an occluder in every third RF (deterministic, so both splits have some)
        if i % 3 == 1:
            s["occluder"] = (round(float(r.uniform(-15, 15)), 1), round(float(r.uniform(5, 20)), 1),
                             round(float(r.uniform(5, 10)), 1))
        else:
            s["occluder"] = None
        out.append(s)
    return out[: LIMIT.get(split, n)]


def references():
    return [OrderedDict(split="ref", rf=f"ref_f{fc}", fc_mhz=fc, seed=999, d_mm=REF_D_MM, roll_deg=0.0,
                        homogeneous=True) for fc in FREQS["check"]]


def airs(split):
    return [OrderedDict(split=split, rf=f"{split[0]}air_f{fc}", fc_mhz=fc, seed=SEED0[split] + 900 + k,
                        d_mm=0.0, roll_deg=0.0, air=True) for k, fc in enumerate(FREQS[split])]


def simulation_order(splits):
    """Airs first, then ROUND["dev"] dev RFs per frequency, then the check RFs (frequencies
    cycling), then the rest of dev: an interrupted run still leaves every frequency of both
    splits."""
    out = [x for sp in splits for x in airs(sp)]
    pools = {sp: scenes(sp) for sp in splits}
    if "dev" in pools:
        out += pools["dev"][: ROUND["dev"] * len(FREQS["dev"])]
        pools["dev"] = pools["dev"][ROUND["dev"] * len(FREQS["dev"]):]
    out += pools.pop("check", [])
    out += pools.pop("dev", [])
    return out


def scatterers(s):
    """Point scatterers of a scene (x, z in pymust's frame, reflection coefficients)."""
    rng = np.random.default_rng(s["seed"])
    _, _, _, h = sf.geometry()
    d, roll = s["d_mm"] * 1e-3, math.radians(s["roll_deg"])
    r0, r1 = RADIUS, RADIUS + DEPTH + 2e-3
    t0, t1 = -SPAN / 2 - MARGIN, SPAN / 2 + MARGIN
    area = 0.5 * (t1 - t0) * (r1 * r1 - r0 * r0)
    n = rng.poisson(BAND_DENSITY * area)
    rho = np.sqrt(rng.uniform(r0 * r0, r1 * r1, n))
    t = rng.uniform(t0, t1, n)
    keep_u = rng.uniform(0, 1, n)
    rc = rng.standard_normal(n)
    # depth below the (pressed) tissue surface: below the face where the face is in the tissue,
    # below the flat tilted surface elsewhere
    plane = rho * np.cos(t - roll) - (RADIUS - d)
    u = np.minimum(rho - RADIUS, plane)
    tissue = plane >= 0
    amp = np.ones(n)
    band = np.zeros(n, dtype=bool)
    if not s.get("homogeneous"):
        skin = s["skin_mm"] * 1e-3
        fat_end = skin + s["fat_mm"] * 1e-3
        fascia_end = fat_end + FASCIA_MM * 1e-3
        is_skin = u < skin
        is_fat = (u >= skin) & (u < fat_end)
        is_fascia = (u >= fat_end) & (u < fascia_end)
        amp[is_fat] = 10 ** (s["fat_db"] / 20)
        amp[is_skin] = math.sqrt(10 ** (SKIN_DB / 10) * DENSITY / BAND_DENSITY)
        amp[is_fascia] = math.sqrt(10 ** (s["fascia_db"] / 10) * DENSITY / BAND_DENSITY)
        band |= is_skin | is_fascia
        x = rho * np.sin(t)
        zc = rho * np.cos(t)  # z measured from the centre of curvature
        for (vdeg, vdepth, vdiam) in s["vessels"]:
            vt, vr = math.radians(vdeg), RADIUS + vdepth * 1e-3
            cx, cz = vr * math.sin(vt), vr * math.cos(vt)
            tissue &= (x - cx) ** 2 + (zc - cz) ** 2 > (vdiam * 0.5e-3) ** 2
        if s["occluder"] is not None:
            odeg, odepth, olen = s["occluder"]
            ot, orho = math.radians(odeg), RADIUS + odepth * 1e-3
            q = rho * np.cos(t - ot)           # along the occluder's centre direction
            lateral = np.abs(rho * np.sin(t - ot))
            hit = np.abs(orho * np.tan(t - ot)) <= olen * 0.5e-3  # the radial line crosses it
            seg = (q >= orho) & (q < orho + OCC_THICK_MM * 1e-3) & (lateral <= olen * 0.5e-3) & hit
            behind = hit & (q >= orho + OCC_THICK_MM * 1e-3) & (np.abs(t - ot) < math.pi / 2)
            tissue &= ~behind
            amp[seg] = math.sqrt(10 ** (OCC_DB / 10) * DENSITY / BAND_DENSITY)
            band |= seg
    # thin the dense draw to the muscle/fat density outside the bright bands
    keep = tissue & (band | (keep_u < DENSITY / BAND_DENSITY))
    x = rho[keep] * np.sin(t[keep])
    z = rho[keep] * np.cos(t[keep]) - h
    return x, z, rc[keep] * amp[keep]


# --------------------------------------------------------------------------- simulation

def simulate(s, cache):
    import pymust
    path = os.path.join(cache, f"{s['rf']}.npz")
    if os.path.exists(path):
        return path, 0.0
    t_start = time.time()
    fc = s["fc_mhz"] * 1e6
    fs = 4 * fc
    d, roll = s["d_mm"] * 1e-3, math.radians(s["roll_deg"])
    coupled = np.zeros(N_EL, dtype=bool) if s.get("air") else sf.coupled_mask(d, roll)
    n_t = int(math.ceil(2.2 * (DEPTH + 0.01) / 1540.0 * fs))
    if coupled.any():
        x, z, rc = scatterers(s)
        p = sf.param(fc)
        p.TXapodization = coupled.astype(float).reshape(1, -1)
        rf, _ = pymust.simus(x, z, rc, np.zeros((1, N_EL)), p)
        rf = np.asarray(rf, dtype=np.float64)
        rf[:, ~coupled] = 0.0
        n_scat = x.size
    else:
        rf = np.zeros((n_t, N_EL))
        n_scat = 0
    n_t = max(rf.shape[0], n_t)
    if rf.shape[0] < n_t:
        rf = np.vstack([rf, np.zeros((n_t - rf.shape[0], N_EL))])
    t_simus = time.time() - t_start

    # ring-down of the uncoupled elements' lenses, on their own channels
    ring = sf.ring_down(~coupled, n_t, fc)

    iq_t = pymust.rf2iq(rf, fs, fc)
    iq_r = pymust.rf2iq(ring, fs, fc)
    rng = np.random.default_rng(s["seed"] + 7)
    noise = (rng.standard_normal(rf.shape) + 1j * rng.standard_normal(rf.shape)) / math.sqrt(2)

    gx, gz, _ = sf.grid()
    delays = np.where(coupled, 0.0, np.nan).reshape(1, -1)
    if not coupled.any():
        delays = np.zeros((1, N_EL))  # air: beamform as if every element had fired
    pb = sf.param(fc)
    pb.fnumber = None
    m = pymust.dasmtx(1j * np.array(iq_t.shape), gx, gz, delays, pb)
    das = lambda sig: (m @ sig.flatten(order="F")).reshape(gx.shape, order="F")
    np.savez_compressed(path, tissue=das(iq_t).astype(np.complex64), ring=das(iq_r).astype(np.complex64),
                        noise=das(noise).astype(np.complex64))
    dt = time.time() - t_start
    print(f"simulated {s['rf']} fc={s['fc_mhz']} MHz scatterers={n_scat} simus={t_simus:.1f}s "
          f"total={dt:.1f}s", flush=True)
    return path, dt


# --------------------------------------------------------------------------- display

def tgc_db(kind, fc_mhz):
    """Depth compensation in dB on the rows (depth from the face)."""
    _, _, depth = sf.grid()
    depth_mm = depth[:, 0] * 1e3
    slope = ATTEN * fc_mhz * 2 / 10  # dB per mm: the two-way attenuation at fc
    if kind == "flat":
        g = np.zeros_like(depth_mm)
    elif kind == "linear":
        g = slope * depth_mm
    elif kind == "knee":
        dip = KNEE_DIP_DB * np.clip(1 - depth_mm / KNEE_DIP_MM, 0, 1)
        g = dip + slope * np.minimum(depth_mm, KNEE_MM)
    else:
        raise ValueError(kind)
    return g[:, None]


def settings(split, n):
    """Display setting number n of a split: each axis cycles with its own period (the periods
    are coprime, so n modulo their product visits every combination once)."""
    tr = [(tg, ring) for tg in TGCS[split] for ring in (0, 1)]
    tg, ring = tr[n % len(tr)]
    return dict(dr_db=DRS[split][n % len(DRS[split])], gain_db=GAINS[split][n % len(GAINS[split])],
                tgc=tg, ring=ring)


def render(z, ref, ring_scale, noise_scale, fc_mhz, st):
    iq = z["tissue"] + noise_scale * z["noise"]
    if st["ring"]:
        iq = iq + ring_scale * z["ring"]
    db = 20 * np.log10(np.maximum(np.abs(iq), 1e-30) / ref) + tgc_db(st["tgc"], fc_mhz) + st["gain_db"]
    dr = st["dr_db"]
    return np.clip(np.round((db + dr) / dr * 255), 0, 255).astype(np.uint8)


def fmt_num(v):
    return f"{v:g}"


def frame_name(s, st):
    n = "air" if s.get("air") else f"n{int(s['rf'][1:]):02d}"
    return (f"{s['split']}_f{fmt_num(s['fc_mhz'])}_{n}_dr{st['dr_db']}_g{st['gain_db']:+d}_{st['tgc']}"
            f"{'_ring' if st['ring'] else ''}.png")


COLS = ["file", "split", "rf", "fc_mhz", "d_mm", "roll_deg", "ring", "contact", "first", "last", "mid_col",
        "mid_deg", "lowest_col", "lowest_deg", "dr_db", "gain_db", "tgc", "skin_mm", "fat_mm", "fat_db",
        "fascia_db", "vessels", "occluder", "occ_depth_mm", "occ_deg", "occ_len_mm", "seed"]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out")
    ap.add_argument("--set", choices=["dev", "check", "all"], default="all")
    ap.add_argument("--cache", default="/tmp/simus-grid/cache")
    ap.add_argument("--only", help="simulate this RF id only (timing), no rendering")
    ap.add_argument("--no-render", action="store_true", help="simulate (fill the cache) only")
    ap.add_argument("--k-dev", type=int, default=K, help="display settings per dev RF (default %(default)s)")
    ap.add_argument("--k-check", type=int, default=K, help="display settings per check RF (default %(default)s)")
    ap.add_argument("--n-dev", type=int, help=f"dev RFs to use (default all {N_RF['dev']})")
    ap.add_argument("--n-check", type=int, help=f"check RFs to use (default all {N_RF['check']})")
    ap.add_argument("--render-only", action="store_true",
                    help="render the cached RFs only (skip those not simulated yet)")
    a = ap.parse_args()
    ks = {"dev": a.k_dev, "check": a.k_check}
    LIMIT.update({sp: v for sp, v in (("dev", a.n_dev), ("check", a.n_check)) if v is not None})
    os.makedirs(a.cache, exist_ok=True)
    os.makedirs(a.out, exist_ok=True)
    splits = ["dev", "check"] if a.set == "all" else [a.set]
    refs = references()
    if a.only:
        for s in refs + [x for sp in ("dev", "check") for x in scenes(sp) + airs(sp)]:
            if s["rf"] == a.only:
                simulate(s, a.cache)
        return 0
    used_f = sorted({f for sp in splits for f in FREQS[sp]})
    cached = lambda s: a.render_only is False or os.path.exists(os.path.join(a.cache, f"{s['rf']}.npz"))
    if not a.render_only:
        for s in refs:
            if s["fc_mhz"] in used_f:
                simulate(s, a.cache)
        for s in simulation_order(splits):
            simulate(s, a.cache)
    if a.no_render:
        return 0

    # per frequency: the 0 dB level (99.9th percentile of the linear-TGC envelope of the
    # full-contact frame), and the ring-down and noise scales (set on the dev air frame)
    cal = {}
    for f in used_f:
        zr = np.load(os.path.join(a.cache, f"ref_f{f}.npz"))
        ref = float(np.percentile(np.abs(zr["tissue"]) * 10 ** (tgc_db("linear", f) / 20), 99.9))
        za = np.load(os.path.join(a.cache, f"dair_f{f}.npz")) if f in FREQS["dev"] else \
            np.load(os.path.join(a.cache, f"cair_f{f}.npz"))
        ring_scale = ref * 10 ** (RING_DB / 20) / float(np.max(np.abs(za["ring"])))
        noise_scale = ref * 10 ** (NOISE_DB / 20) / float(np.sqrt(np.mean(np.abs(za["noise"]) ** 2)))
        cal[f] = (ref, ring_scale, noise_scale)
        print(f"fc {f} MHz: reference level {ref:.4g}", flush=True)

    # keep rows of a split not being regenerated
    mpath = os.path.join(a.out, "manifest.csv")
    rows = []
    if os.path.exists(mpath):
        with open(mpath) as fh:
            rows = [r for r in csv.DictReader(fh) if r["split"] not in splits]
    def emit(s, n, head, tail):
        """Renders RF `s` under display settings n, n + 1, ... of its split (K of them), writes
        the frames and their manifest rows (`head`, the settings, `tail`); returns the next n."""
        z = np.load(os.path.join(a.cache, f"{s['rf']}.npz"))
        for _ in range(ks[s["split"]]):
            st = settings(s["split"], n)
            n += 1
            fname = frame_name(s, st)
            sf.write_png(os.path.join(a.out, fname), render(z, *cal[s["fc_mhz"]], s["fc_mhz"], st))
            rows.append(dict(file=fname, **head, **st, **tail))
        return n

    for sp in splits:
        for old in os.listdir(a.out):  # frames of an earlier rendering of this split
            if old.startswith(sp + "_") and old.endswith(".png"):
                os.remove(os.path.join(a.out, old))
        n = 0
        k_per_rf = ks[sp]
        for s in scenes(sp):
            if not cached(s):
                print(f"not simulated yet, skipped: {s['rf']}", flush=True)
                n += k_per_rf  # the other RFs keep their settings
                continue
            t = sf.truth(s["d_mm"], s["roll_deg"]) or {}
            occ = s["occluder"]
            n = emit(s, n, dict(split=sp, rf=s["rf"], fc_mhz=s["fc_mhz"], d_mm=s["d_mm"],
                                roll_deg=s["roll_deg"], contact=int(bool(t)), **t),
                     dict(skin_mm=s["skin_mm"], fat_mm=s["fat_mm"], fat_db=s["fat_db"],
                          fascia_db=s["fascia_db"],
                          vessels=";".join(f"{a_}/{b}/{c}" for a_, b, c in s["vessels"]),
                          occluder=int(occ is not None),
                          occ_depth_mm=occ[1] if occ else "", occ_deg=occ[0] if occ else "",
                          occ_len_mm=occ[2] if occ else "", seed=s["seed"]))
        n = 0
        for s in airs(sp):
            n = emit(s, n, dict(split=sp, rf=s["rf"], fc_mhz=s["fc_mhz"], d_mm=0.0, roll_deg=0.0, contact=0),
                     dict(vessels="", occluder=0, seed=s["seed"]))
    order = {"dev": 0, "check": 1}
    rows.sort(key=lambda r: (order[r["split"]], r["file"]))
    with open(mpath, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLS)
        w.writeheader()
        for r in rows:
            w.writerow(r)
    write_readme(a.out, rows)
    print(f"wrote {len(rows)} frames", flush=True)
    return 0


# --------------------------------------------------------------------------- README

README_HEAD = """\
# Reference grid of physics-based B-mode frames (SIMUS, display settings of a lab)

Frames of the project's convex probe (128 elements, radius 50 mm, span 48 deg) pressed into a
layered tissue phantom, simulated with pymust 0.1.9's SIMUS (a Python port of the MUST
toolbox, linear acoustics from point scatterers) and beamformed with pymust's `dasmtx`, then
rendered under many display settings. Written by `tools/simus_grid.py`:

```sh
python3 -m venv /tmp/simus-venv
/tmp/simus-venv/bin/pip install pymust==0.1.9 numpy scipy pillow
nice -n 10 /tmp/simus-venv/bin/python tools/simus_grid.py fixtures/simus-grid \\
    {CMDARGS}
```

One process; {cost}. The beamformed I/Q of every RF is cached in `/tmp/simus-grid/cache`
(`--cache DIR`), so a second run only re-renders (seconds). `--set dev` or `--set check`
regenerates one split and keeps the other's rows in the manifest. Tests read these files; they
never run SIMUS. `fixtures/simus/` (the single-setting set) is separate and unchanged.

## Frames

8-bit greyscale PNG, 128 columns (one per element direction; column j at element j's angle,
linear in j, the core's `direction = +1`, as in `fixtures/simus`) by 512 rows (0 to 50 mm
beyond the face, 0.098 mm a row), row-major. Names:
`<split>_f<MHz>_<nNN|air>_dr<DR>_g<gain>_<tgc>[_ring].png`, e.g.
`dev_f3.5_n07_dr40_g-9_flat_ring.png` (RF 7 of the dev split). `manifest.csv` has one row a
frame.

## Physics of one RF (one SIMUS run: one geometry + tissue + frequency)

- Probe as in `tools/simus_frames.py`: pitch from the arc, kerf 0.03 mm, bandwidth 75 %,
  c = 1540 m/s, attenuation 0.5 dB/cm/MHz, sampling fs = 4 fc; fc = 2.5, 3.5, 5 or 6 MHz.
- Geometry: the arc is pressed d into a half-plane of tissue whose surface normal is tilted by
  the roll; d uniform in 0.5–4 mm and roll in −20…+20 deg, drawn per split as a Latin
  hypercube (one value per stratum, seeded) so that a small split still spans both ranges.
  Element j is coupled when `cos(theta_j - roll) >= 1 - d / r` (r = 50 mm).
- Tissue (scatterers only in front of the face and inside the tissue; density 8 per mm^2 in
  fat and muscle, reflection coefficients N(0, 1) times the layer's amplitude). Layers run
  parallel to the pressed surface: depth u below the face where the face is in the tissue,
  below the flat tilted surface elsewhere (the layers follow the indentation, as skin and fat
  do under a probe):
  - skin line: u < 0.3–0.5 mm (drawn per RF), +8 dB (backscattered intensity) relative to
    muscle;
  - subcutaneous fat: thickness 1–6 mm below the skin, at −15…0 dB relative to muscle (both
    drawn per RF);
  - fascia: a 0.3 mm bright line at the fat/muscle interface, +6…+12 dB (drawn per RF);
  - muscle below, 0 dB.
  - Skin line, fascia and occluder are drawn at 4x the density (amplitudes scaled so the
    levels above are intensities), so the thin lines are continuous.
  - vessels: 0–2 per RF, anechoic (no scatterers), circular, diameter 2–6 mm, centre at
    8–35 mm from the face along the radial line at −20…+20 deg (drawn per RF; they may cut
    into the fat or the fascia).
  - occluder (every third RF: RF 2, 5, 8, …): a straight bone-like segment 5–10 mm long,
    0.5 mm thick, +20 dB, perpendicular to the radial line at −15…+15 deg and 5–20 mm from
    the face; no scatterers behind it along any radial line from the centre of curvature that
    crosses it (an acoustic shadow; SIMUS has no multiple scattering, so the shadow is made
    by the scene: the beamformer's side lobes still leak into it a little).
- SIMUS: a diverging wave (zero delays on the convex arc) sent by the coupled elements only
  (TX apodisation 0 elsewhere); the RF of the uncoupled elements is zeroed (behind an air gap
  an element receives nothing).
- Lens ring-down of each uncoupled element (kept as a separate beamformed component, so that
  it is a display choice): echoes every 2 L / c_lens (L = 0.6 mm, c_lens = 1000 m/s), ratio
  0.5 per round trip, 10 bounces, the first at −6 dB of the reference level.
- `rf2iq`, then `dasmtx` delay-and-sum (f-number from the element directivity, the transmit
  sub-aperture as NaN delays) on the polar grid: one column per element direction, 512
  samples from the face to 50 mm beyond it.
- Electronic noise: complex Gaussian I/Q noise at −75 dB of the reference level, beamformed
  like the echoes.
- Per frequency, one full-contact reference RF (d = 4.5 mm, roll 0: every element coupled;
  homogeneous muscle, no skin or fat) sets the fixed 0 dB level: the 99.9th percentile of its
  envelope under the linear TGC. The same level serves every frame of that frequency
  whatever its TGC curve, so a flat TGC gives a darker deep image, and an air frame stays
  dark. Ring-down and noise scales are set per frequency on the air RF (every element
  uncoupled; beamformed as if every element had fired), as in `tools/simus_frames.py`.
- Air RFs: no tissue (noise, and ring-down when the setting asks for it), one per frequency
  and split (other noise seeds in the check split).

## Display (applied to the cached beamformed I/Q, never re-simulated)

pixel = clip(round((20 log10(env · tgc / ref) + gain + DR) / DR · 255), 0, 255), with env the
magnitude of tissue + noise (+ ring-down), ref the reference level of the frequency.
- DR: 40, 50, 60, 70, 80 dB; gain: −9, −6, −3, 0, +3, +6, +9 dB; ring-down off/on.
- TGC curves (dB on depth z from the face; a = 0.5 · fc[MHz] · 2 / 10 dB/mm, the two-way
  attenuation at fc):
  - `flat`: 0 dB (no depth compensation; at 6 MHz the bottom of the image is 30 dB down);
  - `linear`: a · z;
  - `knee`: a near-field dip of −9 dB at the face rising linearly to 0 at 10 mm, plus a · z
    up to 30 mm, held beyond (a user's slider curve: near field turned down, deep field
    under-compensated).
- K display settings per RF (and per air RF; K per split below), chosen deterministically: the split's
  frames are numbered n = 0, 1, 2, … in RF order; frame n takes DR value n mod (number of DR
  values), gain value n mod (number of gains), and (TGC, ring) pair n mod (number of pairs).
  The periods are coprime (dev 3, 5, 4 → every combination once in 60 frames; check 5, 7, 6
  → every combination once in 210), so every value of every axis appears on many frames, every
  RF sees three or more DRs and five or more gains, and the hard corners appear (low DR with
  negative gain, high gain with high DR, flat TGC at 6 MHz); the counts are below. Air RFs are
  numbered the same way, from 0.

## Dev/check split (by seed and by setting)

- dev (tuning): RF seeds 20001+ (geometry Latin hypercube seed 20000), air 20900+; fc 2.5,
  3.5, 6 MHz (RF i at frequency i mod 3); DR 40, 60, 80; gain −9, −3, 0, +6, +9; TGC flat,
  linear.
- check (never for tuning): RF seeds 30001+ (Latin hypercube seed 30000), air 30900+; every
  value: fc 2.5, 3.5, 5, 6 MHz (RF i at frequency i mod 4); DR 40–80; gain −9…+9; TGC flat,
  linear, knee. Check-only values, that
  no dev frame has: **5 MHz, DR 50 and 70 dB, gain −6 and +3 dB, TGC `knee`**.
- The geometry and tissue of a split are drawn from its own seeds; the reference RFs (seed
  999) serve both.

## What the frames show (for a localiser)

- Coupled columns: a bright skin line in the first 3–5 rows, then the fat (down to −15 dB:
  a dark band 1–6 mm thick right under the skin line, the region where the contact edge is
  usually read), the fascia line, muscle speckle. They are dim at low DR with negative gain
  (at DR 40 dB, gain −9 dB, muscle speckle sits in the lower half of the grey scale and
  −15 dB fat is black), below an occluder (a shadow from 5–20 mm down to the bottom, in
  coupled columns), in vessels, and deep at high frequency with a flat TGC (6 MHz: 30 dB
  down at 50 mm). The `knee` TGC turns the first 10 mm down by up to 9 dB.
- Uncoupled columns receive nothing of their own: they show the electronic noise floor
  (visible only at high gain and high DR), the lens ring-down arcs in `_ring` frames (bright
  in the first millimetres), and the side lobes of the coupled aperture: the apparent coupled
  region widens with depth, so the contact edge is sharpest near the face.
- Air frames: noise, and horizontal ring-down bands in the first millimetres in `_ring`
  frames; no speckle.

## manifest.csv

`file`, `split`, `rf` (RF id: `dNN`/`cNN`, `dair_f…`/`cair_f…`), `fc_mhz`, `d_mm`,
`roll_deg`, `ring`, `contact`; truth exactly as `fixtures/simus/manifest.csv`: `first`/`last`
coupled element (columns), their midpoint `mid_col`/`mid_deg`, the lowest arc point
`lowest_col`/`lowest_deg`; display: `dr_db`, `gain_db`, `tgc`; tissue: `skin_mm`, `fat_mm`,
`fat_db`, `fascia_db`, `vessels` (`deg/depth_mm/diameter_mm` separated by `;`), `occluder`
(0/1), `occ_depth_mm`, `occ_deg`, `occ_len_mm`; `seed` (of the RF's scatterers and draws).
"""


def write_readme(out, rows):
    axes = [("fc_mhz", "frequency (MHz)"), ("dr_db", "DR (dB)"), ("gain_db", "gain (dB)"), ("tgc", "TGC"),
            ("ring", "ring-down")]
    lines = ["", "## Frames per setting value", "",
             "Tissue frames (air frames in brackets), per split:", ""]
    lines += ["| axis | value | dev | check |", "|---|---|---|---|"]
    for key, label in axes:
        def num(v):
            try:
                return (0, float(v), "")
            except ValueError:
                return (1, 0.0, v)
        vals = sorted({str(r[key]) for r in rows}, key=num)
        for v in vals:
            cell = []
            for sp in ("dev", "check"):
                t = sum(1 for r in rows if r["split"] == sp and str(r[key]) == v and int(r["contact"]))
                ai = sum(1 for r in rows if r["split"] == sp and str(r[key]) == v and not int(r["contact"]))
                cell.append(f"{t} ({ai})" if t or ai else "–")
            lines.append(f"| {label} | {v} | {cell[0]} | {cell[1]} |")
    tot = Counter((r["split"], int(r["contact"])) for r in rows)
    lines.append(f"| all | | {tot[('dev', 1)]} ({tot[('dev', 0)]}) | {tot[('check', 1)]} ({tot[('check', 0)]}) |")
    hard = lambda sp, f: sum(1 for r in rows if r["split"] == sp and int(r["contact"]) and f(r))
    lines += ["", "Hard corners (tissue frames, dev / check):", ""]
    for label, f in [("DR <= 50 dB and gain < 0", lambda r: int(r["dr_db"]) <= 50 and int(r["gain_db"]) < 0),
                     ("DR 40 dB and gain -9 dB", lambda r: int(r["dr_db"]) == 40 and int(r["gain_db"]) == -9),
                     ("gain >= +6 dB and DR >= 70 dB", lambda r: int(r["gain_db"]) >= 6 and int(r["dr_db"]) >= 70),
                     ("flat TGC at >= 5 MHz", lambda r: r["tgc"] == "flat" and float(r["fc_mhz"]) >= 5),
                     ("occluder", lambda r: int(r["occluder"]) == 1),
                     ("one or more vessels", lambda r: r["vessels"] != "")]:
        lines.append(f"- {label}: {hard('dev', f)} / {hard('check', f)}")
    rfs = OrderedDict()
    for r in rows:
        if int(r["contact"]):
            rfs.setdefault(r["rf"], r)
    lines += ["", "RFs:", "", "| rf | fc MHz | d mm | roll deg | coupled | fat mm | fat dB | vessels | occluder depth mm |",
              "|---|---|---|---|---|---|---|---|---|"]
    for rf, r in rfs.items():
        lines.append(f"| {rf} | {r['fc_mhz']} | {r['d_mm']} | {r['roll_deg']} | {r['first']}–{r['last']} | "
                     f"{r['fat_mm']} | {r['fat_db']} | {r['vessels'] or '–'} | {r['occ_depth_mm'] or '–'} |")
    cost = COST_NOTE
    per = {}
    for sp in ("dev", "check"):
        tissue_rfs = Counter(r["rf"] for r in rows if r["split"] == sp and int(r["contact"]))
        per[sp] = (len(tissue_rfs), max(tissue_rfs.values()) if tissue_rfs else 0)
    if per["check"][0]:
        args = (f"--set all --n-dev {per['dev'][0]} --n-check {per['check'][0]} "
                f"--k-dev {per['dev'][1]} --k-check {per['check'][1]}")
    else:
        args = f"--set dev --n-dev {per['dev'][0]} --k-dev {per['dev'][1]}"
    lines[1:1] = ["", "## How many", "",
                  f"- dev: {per['dev'][0]} RFs of the {N_RF['dev']} the generator defines (the first, in RF order),"
                  f" K = {per['dev'][1]} display settings each, and one air RF per dev frequency under K"
                  " settings;",
                  (f"- check: {per['check'][0]} RFs of the {N_RF['check']} defined, K = {per['check'][1]},"
                   " and one air RF per frequency;") if per["check"][0] else
                  "- check: not rendered yet (`--set check`);",
                  "- the rest of the defined RFs were not simulated for lack of CPU time on the shared machine"
                  " (without `--n-dev`/`--n-check` the generator simulates them all: about " + FULL_COST + ");"
                  " K is larger than the 8 first planned so that each setting value still has many frames.",
                  ""]
    with open(os.path.join(out, "README.md"), "w") as fh:
        fh.write(README_HEAD.replace("{cost}", cost).replace("{CMDARGS}", args) + "\n".join(lines) + "\n")


COST_NOTE = ("measured here on one core shared with compiles and another generator (load 5–9 "
             "on 2 cores): 56–250 s per RF at 2.5 MHz, 107–300 s at 3.5 MHz, 226–490 s at 5 MHz, "
             "158–680 s at 6 MHz, depending on the load (about 33k scatterers; the SIMUS cost grows "
             "with fc, the number of frequency samples)")
FULL_COST = "3 h on one loaded core"

if __name__ == "__main__":
    sys.exit(main())
