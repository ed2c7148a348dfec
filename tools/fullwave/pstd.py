"""A 2-D k-space pseudospectral (PSTD) solver of first-order linear acoustics, float32.

Fields on a regular grid (axis 0 = z, axis 1 = x, spacing `dx` on both):
  pressure p and the split acoustic density rho_x + rho_z at the cell centres,
  particle velocity u_x at (z, x + dx/2) and u_z at (z + dx/2, x) (staggered grid).

One time step (leapfrog, velocity half a step behind pressure):
  u_x <- f_x' (f_x' u_x - dt / rho0_x' * d/dx+ p)
  u_z <- f_z' (f_z' u_z - dt / rho0_z' * d/dz+ p)
  rho_x <- f_x (f_x rho_x - dt rho0 * d/dx- u_x)
  rho_z <- f_z (f_z rho_z - dt rho0 * d/dz- u_z)
  p = c0^2 (rho_x + rho_z)
where d/dx+- is the spectral derivative with the half-cell shift, computed with real FFTs
(`scipy.fft.rfft2`, the same real transform as `numpy.fft.rfft2`, about four times faster here),
multiplied by the k-space correction kappa = sinc(c_ref |k| dt / 2) (c_ref = the largest sound
speed, which makes the scheme exact in time for a homogeneous medium at c_ref and stable for a
CFL number below 1/sqrt(2)). The Nyquist rows of the derivative operators are zeroed.

The factors f are exp(-(sigma_pml + a) dt / 2): a perfectly matched layer of `pml` cells on
each side of the axis it damps (sigma = pml_alpha * c_ref / dx * (distance / pml)^4), and a
loss rate `a = alpha * c0` (1/s) from an amplitude attenuation `alpha` (Np/m) given per cell.
The loss is applied alike to velocity and density, so it does not change the impedance of the
medium (a lossy layer of the same rho0 c0 reflects like a lossless one); its attenuation is
frequency independent (alpha at every frequency).

Additive pressure source: a spatial pattern (a grid array, e.g. 1 on the source cells) times one
time signal; the increment signal[n] * pattern is added to p at step n (half to each split
density), after filtering the pattern with the source k-space correction cos(c_ref |k| dt / 2)
(without it a point source's amplitude and phase drift with frequency). The increment added at
step n is the source integrated over [t_n, t_n+1]; the pressure recorded after step n is
p(t_n+1). Sensors record p at given cells every step.
"""

import math

import numpy as np
import scipy.fft as sfft


def pml_profile(n, npml, alpha, c_ref, dx, staggered):
    """Absorption (1/s) along one axis of n cells, PML of npml cells at both ends."""
    if npml <= 0:
        return np.zeros(n)
    x = np.arange(n, dtype=float) + (0.5 if staggered else 0.0)
    d = np.zeros(n)
    lo = npml - x  # distance into the low-side layer, cells
    hi = x - (n - 1 - npml)
    d = np.maximum(np.maximum(lo, hi), 0.0) / npml
    return alpha * c_ref / dx * d ** 4


class Solver:
    def __init__(self, c0, rho0, alpha, dx, dt, pml=20, pml_alpha=2.0, pml_x=True, pml_z=True,
                 c_ref=None):
        c0 = np.asarray(c0, dtype=float)
        rho0 = np.asarray(rho0, dtype=float)
        alpha = np.broadcast_to(np.asarray(alpha, dtype=float), c0.shape)
        self.shape = nz, nx = c0.shape
        self.dx, self.dt = dx, dt
        self.c_ref = float(c0.max() if c_ref is None else c_ref)
        f32 = np.float32

        kx = 2 * math.pi * sfft.rfftfreq(nx, dx)
        kz = 2 * math.pi * sfft.fftfreq(nz, dx)
        KZ, KX = np.meshgrid(kz, kx, indexing="ij")
        kappa = np.sinc(self.c_ref * np.hypot(KX, KZ) * dt / 2 / math.pi)
        zero_x = np.ones_like(KX)
        zero_z = np.ones_like(KZ)
        if nx % 2 == 0:
            zero_x[:, -1] = 0.0
        if nz % 2 == 0:
            zero_z[nz // 2, :] = 0.0
        c64 = np.complex64
        self.dxp = (1j * KX * np.exp(1j * KX * dx / 2) * kappa * zero_x).astype(c64)
        self.dxm = (1j * KX * np.exp(-1j * KX * dx / 2) * kappa * zero_x).astype(c64)
        self.dzp = (1j * KZ * np.exp(1j * KZ * dx / 2) * kappa * zero_z).astype(c64)
        self.dzm = (1j * KZ * np.exp(-1j * KZ * dx / 2) * kappa * zero_z).astype(c64)

        # staggered material values: mean of the two neighbouring cells (periodic wrap only
        # matters at the outer edge, inside the PML)
        rho_sx = 0.5 * (rho0 + np.roll(rho0, -1, axis=1))
        rho_sz = 0.5 * (rho0 + np.roll(rho0, -1, axis=0))
        loss = alpha * c0  # 1/s
        loss_sx = 0.5 * (loss + np.roll(loss, -1, axis=1))
        loss_sz = 0.5 * (loss + np.roll(loss, -1, axis=0))
        if not pml_x:
            rho_sx[:, -1] = rho0[:, -1]
        if not pml_z:
            rho_sz[-1, :] = rho0[-1, :]

        npx = pml if pml_x else 0
        npz = pml if pml_z else 0
        sx = pml_profile(nx, npx, pml_alpha, self.c_ref, dx, False)[None, :]
        sxs = pml_profile(nx, npx, pml_alpha, self.c_ref, dx, True)[None, :]
        sz = pml_profile(nz, npz, pml_alpha, self.c_ref, dx, False)[:, None]
        szs = pml_profile(nz, npz, pml_alpha, self.c_ref, dx, True)[:, None]
        self.fx = np.exp(-(sx + loss) * dt / 2).astype(f32)
        self.fz = np.exp(-(sz + loss) * dt / 2).astype(f32)
        self.fxs = np.exp(-(sxs + loss_sx) * dt / 2).astype(f32)
        self.fzs = np.exp(-(szs + loss_sz) * dt / 2).astype(f32)
        self.dt_rho_sx = (dt / rho_sx).astype(f32)
        self.dt_rho_sz = (dt / rho_sz).astype(f32)
        self.dt_rho0 = (dt * rho0).astype(f32)
        self.c2 = (c0 ** 2).astype(f32)
        self.c0 = c0
        self.src_kappa = np.cos(self.c_ref * np.hypot(KX, KZ) * dt / 2).astype(c64)

        self.p = np.zeros(self.shape, f32)
        self.ux = np.zeros(self.shape, f32)
        self.uz = np.zeros(self.shape, f32)
        self.rx = np.zeros(self.shape, f32)
        self.rz = np.zeros(self.shape, f32)

    def run(self, n_steps, pattern=None, signal=None, sens_idx=None, check_every=200):
        """Run n_steps with the source `pattern` (grid array) x `signal` (>= n_steps samples, or
        None); sens_idx are (iz, ix) index arrays. Returns the sensor pressure (n_steps x
        n_sensors, float32)."""
        s = self.shape
        rf, irf = sfft.rfft2, sfft.irfft2
        if pattern is not None:
            pat = irf(self.src_kappa * rf(np.asarray(pattern, np.float32)), s)
            pat = (pat * 0.5 / self.c0 ** 2).astype(np.float32)
            rows = np.flatnonzero(np.abs(pat).max(axis=1) > 1e-6 * np.abs(pat).max())
            r0, r1 = rows[0], rows[-1] + 1  # the band of rows the filtered source touches
            pat = pat[r0:r1]
            signal = np.asarray(signal, np.float32)
        nsens = 0 if sens_idx is None else len(sens_idx[0])
        rec = np.zeros((n_steps, nsens), np.float32)
        p, ux, uz, rx, rz = self.p, self.ux, self.uz, self.rx, self.rz
        for n in range(n_steps):
            P = rf(p)
            ux *= self.fxs
            ux -= self.dt_rho_sx * irf(self.dxp * P, s)
            ux *= self.fxs
            uz *= self.fzs
            uz -= self.dt_rho_sz * irf(self.dzp * P, s)
            uz *= self.fzs
            rx *= self.fx
            rx -= self.dt_rho0 * irf(self.dxm * rf(ux), s)
            rx *= self.fx
            rz *= self.fz
            rz -= self.dt_rho0 * irf(self.dzm * rf(uz), s)
            rz *= self.fz
            if pattern is not None and n < len(signal) and signal[n] != 0.0:
                inc = signal[n] * pat
                rx[r0:r1] += inc
                rz[r0:r1] += inc
            np.add(rx, rz, out=p)
            p *= self.c2
            if nsens:
                rec[n] = p[sens_idx]
            if check_every and n % check_every == 0 and not np.isfinite(p[::8, ::8]).all():
                raise FloatingPointError(f"unstable at step {n}")
        return rec
