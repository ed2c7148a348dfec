#!/usr/bin/env python3
"""Verification of the PSTD solver (`pstd.py`) on small grids, at the frames' grid spacing
(0.125 mm), time step (CFL 0.25 at 1540 m/s) and source pulse (3.5 MHz Gaussian-modulated sine,
60 % -6 dB bandwidth). Exits non-zero if a check fails; prints every measured number.
About 20 s on an idle core (90 s measured with the machine shared).

(a) Propagation. A point source (one cell) in a homogeneous medium of 1000 kg/m^3 on a 320 x 320
    grid; receivers at 6 and 10 mm along x, along z and along the diagonal.
    - arrival time: each received waveform is cross-correlated with the analytic 2-D solution at
      that distance (the source spectrum times omega / (4 c^2) H0^(2)(omega r / c), which carries
      the delay r / c); the measured arrival time is r / c plus the lag of the correlation peak.
      At c = 1540 m/s (= c_ref, every medium of the frames but the air): pass when |lag| <= dt / 2
      (10 ns), correlation >= 0.99 and envelope amplitude within 5 % of the analytic one.
    - sound speed: c_sim = (r2 - r1) / (t2 - t1) from the cross-correlation of the 10 mm and the
      6 mm waveforms of one ray; pass when within 0.1 % of c.
    - the same at c = 1450 m/s with c_ref kept at 1540 m/s (a medium slower than the k-space
      correction's reference speed is slightly dispersive): pass within 0.5 % on the speed,
      2 dt on the lag, correlation >= 0.98.
(b) Reflection. A plane wave (a line source across a 4-cell grid periodic in x, PML in z) at
    normal incidence on a flat interface; receiver row between source and interface. R = the
    reflected pulse projected on the incident one shifted by the measured two-way delay (the
    cross-correlation peak within a quarter period of the geometric delay), over the incident
    energy; also the spectral ratio at the pulse's centre frequency. Theory (Z2 - Z1) / (Z2 + Z1),
    Z = rho c:
    - tissue (1540 m/s, 1000 kg/m^3) / the frames' "air" (343 m/s, 100 kg/m^3, 2000 Np/m loss),
      3.5 MHz pulse: theory -0.9564, pass |R - theory| <= 0.03;
    - tissue / tissue, 1 MHz pulse (10+ points per wavelength): a density step 1000 -> 1100 kg/m^3
      (theory +0.0476) and a sound-speed and density step 1540/1000 -> 1600/1060 (+0.0482); pass
      |R / theory - 1| <= 5 %.
    - printed, not checked: the same two tissue/tissue steps with the 3.5 MHz pulse (3.5 points
      per wavelength), where this scheme under-reflects a density step (about -28 %) and
      over-reflects a sound-speed step (about +21 %); hence the frames' speckle comes from
      density fluctuations and their lens and backing share the tissue's sound speed.
(c) Printed, not checked: one-way transmission of the 3.5 MHz plane wave through a layer of the
    frames' air 1, 2 and 4 cells thick between two tissue half-spaces (how much the thin air
    wedge beside the contact leaks in this model).
"""

import math
import os
import sys
import time

import numpy as np
from scipy.signal import hilbert
from scipy.special import hankel2

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import pstd  # noqa: E402

DX = 0.125e-3
C = 1540.0
DT = 0.25 * DX / C
FC = 3.5e6
BW = 0.60
AIR = dict(c=343.0, rho=100.0, alpha=2000.0)  # the frames' "air" (see frames.py)


def pulse(n_steps, dt=DT, fc=FC, bw=BW):
    """Gaussian-modulated sine (the frames' pulse), centred at 4 sigma."""
    sig_f = bw * fc / (2 * math.sqrt(2 * math.log(2)))
    sig_t = 1 / (2 * math.pi * sig_f)
    t = np.arange(n_steps) * dt
    t0 = 4 * sig_t
    return np.exp(-0.5 * ((t - t0) / sig_t) ** 2) * np.sin(2 * math.pi * fc * (t - t0)), t0


def xcorr_lag(a, b, dt, up=32, expect=None, within=None):
    """Lag (s) of b relative to a at the peak of |cross-correlation| (FFT-upsampled; if
    `expect` is given, only lags within `within` of it), and the normalised peak value."""
    n = len(a) + len(b)
    nf = 1 << (n - 1).bit_length()
    A, B = np.fft.rfft(a, nf), np.fft.rfft(b, nf)
    cc = np.fft.irfft(np.conj(A) * B, nf * up) * up
    lags = np.arange(nf * up)
    lags = np.where(lags < nf * up // 2, lags, lags - nf * up) * dt / up
    score = np.abs(cc)
    if expect is not None:
        score = np.where(np.abs(lags - expect) <= within, score, -1.0)
    k = int(np.argmax(score))
    lag = lags[k] / (dt / up)
    norm = math.sqrt(np.sum(a * a) * np.sum(b * b))
    return lag * dt / up, cc[k] / norm


def analytic_point(src, r, c, dt, cell_area):
    n = len(src)
    nf = 4 * n
    w = 2 * math.pi * np.fft.rfftfreq(nf, dt)
    S = np.fft.rfft(src, nf)
    Q = S * cell_area / dt
    P = np.zeros_like(Q)
    # increment n is the source over [t_n, t_n+1] (centre t_n + dt/2) and sample n is
    # p(t_n+1): on the sample index the record is dt/2 ahead of the sampled source
    P[1:] = w[1:] * Q[1:] / (4 * c * c) * hankel2(0, w[1:] * r / c) * np.exp(1j * w[1:] * dt / 2)
    return np.fft.irfft(P, nf)[:n]


def check_point(c, results, tol_c=1e-3, tol_lag=0.5, min_corr=0.99):
    n = 320
    rho = 1000.0
    shape = (n, n)
    sim = pstd.Solver(np.full(shape, c), np.full(shape, rho), 0.0, DX, DT, pml=20, c_ref=C)
    s0 = (n // 2 - 60, n // 2 - 60)
    cells = {}
    for name, (dz, dx) in {"x": (0, 1), "z": (1, 0), "diag": (1, 1)}.items():
        for r_mm in (6.0, 10.0):
            k = r_mm * 1e-3 / DX / math.hypot(dz, dx)
            if name == "diag":
                k = round(k)
                r = k * math.sqrt(2) * DX
            else:
                k = round(k)
                r = k * DX
            cells[(name, r_mm)] = ((s0[0] + dz * k, s0[1] + dx * k), r)
    keys = list(cells)
    sens = (np.array([cells[k][0][0] for k in keys]), np.array([cells[k][0][1] for k in keys]))
    steps = int(math.ceil((11.5e-3 * math.sqrt(1) / c + 2e-6) / DT))
    src, _ = pulse(steps)
    pat = np.zeros(shape); pat[s0] = 1.0
    rec = sim.run(steps, pat, src, sens).astype(float)
    ok = True
    arrivals = {}
    for i, key in enumerate(keys):
        r = cells[key][1]
        ana = analytic_point(src, r, c, DT, DX * DX)
        lag, corr = xcorr_lag(ana, rec[:, i], DT)
        amp = np.max(np.abs(hilbert(rec[:, i]))) / np.max(np.abs(hilbert(ana)))
        arrivals[key] = r / c + lag
        good = abs(lag) <= tol_lag * DT and corr >= min_corr and abs(amp - 1) <= 0.05
        ok &= good
        print(f"  c={c:.0f} ray {key[0]:4s} r={r * 1e3:7.4f} mm: arrival {(r / c + lag) * 1e6:8.4f} us vs r/c "
              f"{r / c * 1e6:8.4f} us (lag {lag * 1e9:+6.2f} ns, limit {tol_lag * DT * 1e9:.1f}), "
              f"corr {corr:.5f}, amplitude/analytic {amp:.4f}  {'ok' if good else 'FAIL'}")
    for name in ("x", "z", "diag"):
        (_, r1), (_, r2) = cells[(name, 6.0)], cells[(name, 10.0)]
        lag, _ = xcorr_lag(rec[:, keys.index((name, 6.0))], rec[:, keys.index((name, 10.0))], DT)
        c_sim = (r2 - r1) / lag
        good = abs(c_sim / c - 1) <= tol_c
        ok &= good
        print(f"  c={c:.0f} ray {name:4s}: simulated sound speed {c_sim:9.3f} m/s "
              f"({(c_sim / c - 1) * 100:+.4f} %, limit {tol_c * 100:.1f} %)  {'ok' if good else 'FAIL'}")
    results.append(ok)


def check_reflection(label, m1, m2, results, tol_abs=None, tol_rel=None, fc=FC, info=False):
    nz, nx = 700, 4
    iz_src, iz_rec, iz_if = 40, 120, 400
    c = np.empty((nz, nx)); rho = np.empty((nz, nx)); alpha = np.zeros((nz, nx))
    c[:iz_if], rho[:iz_if] = m1["c"], m1["rho"]
    c[iz_if:], rho[iz_if:] = m2["c"], m2["rho"]
    alpha[iz_if:] = m2.get("alpha", 0.0)
    sim = pstd.Solver(c, rho, alpha, DX, DT, pml=20, pml_x=False, c_ref=C)
    # the interface lies between the last cell of medium 1 and the first of medium 2
    t_if = (iz_if - 0.5 - iz_rec) * DX / m1["c"]
    t_in = (iz_rec - iz_src) * DX / m1["c"]
    _, t0 = pulse(1, fc=fc)
    steps = int(math.ceil((t_in + 2 * t_if + 2 * t0 + 1e-6) / DT))
    src, t0 = pulse(steps, fc=fc)
    pat = np.zeros((nz, nx)); pat[iz_src] = 1.0
    rec = sim.run(steps, pat, src, (np.array([iz_rec]), np.array([0])))[:, 0].astype(float)
    t = np.arange(steps) * DT
    mid = t0 + t_in + t_if  # between the incident and the reflected pulse
    inc = np.where(t < mid, rec, 0.0)
    ref = np.where(t >= mid, rec, 0.0)
    lag, _ = xcorr_lag(inc, ref, DT, expect=2 * t_if, within=0.25 / fc)
    # signed amplitude ratio: projection of the reflected pulse on the shifted incident one
    n = len(rec)
    f = np.fft.rfftfreq(n, DT)
    inc_shift = np.fft.irfft(np.fft.rfft(inc) * np.exp(-2j * math.pi * f * lag), n)
    R = float(np.dot(ref, inc_shift) / np.dot(inc_shift, inc_shift))
    # the same ratio per frequency, at the centre frequency and at 1 and 3.5 MHz
    nf = 1 << 14
    ff = np.fft.rfftfreq(nf, DT)
    H = np.fft.rfft(ref, nf) / np.fft.rfft(inc, nf) * np.exp(2j * math.pi * ff * lag)
    spec = {f0: H[int(round(f0 / ff[1]))].real for f0 in sorted({fc, 1e6, 3.5e6})
            if abs(f0 - fc) <= 0.6 * fc}
    z1, z2 = m1["c"] * m1["rho"], m2["c"] * m2["rho"]
    theory = (z2 - z1) / (z2 + z1)
    if tol_abs is not None:
        good = abs(R - theory) <= tol_abs
        lim = f"|R - theory| <= {tol_abs}"
    else:
        good = abs(R / theory - 1) <= tol_rel
        lim = f"|R / theory - 1| <= {tol_rel * 100:.0f} %"
    results.append(good)
    per_f = ", ".join(f"{f0 / 1e6:.1f} MHz {h:+.4f}" for f0, h in spec.items())
    print(f"  {label}, {fc / 1e6:.1f} MHz pulse: R = {R:+.5f}, theory {theory:+.5f} ({lim}; per frequency "
          f"{per_f}; two-way delay {lag * 1e6:.3f} us vs {2 * t_if * 1e6:.3f} us)  "
          f"{'(not checked)' if info else 'ok' if good else 'FAIL'}")


def gap_transmission(cells_list=(1, 2, 4)):
    """Printed, not checked: one-way transmission of a plane wave through a thin layer of the
    frames' air between two tissue half-spaces, against no layer (energy at a receiver beyond)."""
    nz, nx, g0, src_z = 500, 4, 250, 60
    out = {}
    for gap in (0,) + tuple(cells_list):
        c = np.full((nz, nx), 1540.0); rho = np.full((nz, nx), 1000.0); alpha = np.zeros((nz, nx))
        c[g0:g0 + gap], rho[g0:g0 + gap], alpha[g0:g0 + gap] = AIR["c"], AIR["rho"], AIR["alpha"]
        sim = pstd.Solver(c, rho, alpha, DX, DT, pml=20, pml_x=False, c_ref=C)
        steps = int((400 * DX / C + 2e-6) / DT)
        src, _ = pulse(steps)
        pat = np.zeros((nz, nx)); pat[src_z] = 1.0
        rec = sim.run(steps, pat, src, (np.array([g0 + 104]), np.array([0])))[:, 0].astype(float)
        out[gap] = float(np.sum(rec ** 2))
    txt = ", ".join(f"{g} cell{'s' if g > 1 else ''} ({g * DX * 1e3:.3f} mm) {10 * math.log10(out[g] / out[0]):+.1f} dB"
                    for g in cells_list)
    print(f"  (not checked) one-way transmission through a thin air layer, 3.5 MHz pulse: {txt}")
    print("   (thin-layer theory, |T| ~ 2 K_air / (omega l Z_tissue): a 0.125 mm layer of this air -45 dB, of real air"
          " -83 dB; a layer of a few cells is not resolved by the spectral operators and leaks)")


def main():
    t_start = time.perf_counter()
    results = []
    print(f"grid {DX * 1e3} mm, dt {DT * 1e9:.2f} ns (CFL 0.25 at {C:.0f} m/s), pulse {FC / 1e6} MHz, {BW * 100:.0f} % bandwidth")
    print("(a) point source: arrival time and sound speed")
    check_point(C, results)
    check_point(1450.0, results, tol_c=5e-3, tol_lag=2.0, min_corr=0.98)
    print("(b) plane-wave reflection coefficient at normal incidence")
    tissue = dict(c=1540.0, rho=1000.0)
    check_reflection("tissue/air (343 m/s, 100 kg/m^3, 2000 Np/m)", tissue, AIR, results, tol_abs=0.03)
    check_reflection("tissue/tissue density step 1000->1100", tissue, dict(c=1540.0, rho=1100.0), results,
                     tol_rel=0.05, fc=1e6)
    check_reflection("tissue/tissue 1540/1000 -> 1600/1060", tissue, dict(c=1600.0, rho=1060.0), results,
                     tol_rel=0.05, fc=1e6)
    print("  (informational, not checked: the same tissue/tissue interfaces with the 3.5 MHz pulse)")
    check_reflection("tissue/tissue density step 1000->1100", tissue, dict(c=1540.0, rho=1100.0), [], tol_rel=0.05, info=True)
    check_reflection("tissue/tissue 1540/1000 -> 1600/1060", tissue, dict(c=1600.0, rho=1060.0), [], tol_rel=0.05, info=True)
    gap_transmission()
    dt = time.perf_counter() - t_start
    ok = all(results)
    print(f"{'PASS' if ok else 'FAIL'}: {sum(results)}/{len(results)} checks passed in {dt:.1f} s")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
