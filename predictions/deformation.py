"""Blade deformation of a mode, for plots (thesis Section 3.7, eq. 3.152-3.156).

From an eigenvector of the flexible model (multi-blade coordinates xi, Section 3.1.11):

1. real modal motion xi(t) = Re(phi e^{lambda t}) (eq. 3.137-3.141);
2. back to the rotating blade coordinates with the inverse MBC y = T(t) xi (eq. 3.152),
   at the blade azimuths alpha_n = (n-1) 2 pi / N + Omega t (eq. 3.26);
3. deformation fields h, w, v, theta_t along the blade from the shape functions
   (eq. 3.10-3.13);
4. the deformed elastic axis in the frame R2 of the propeller centre (eq. 3.153-3.156):
   x2 = -v, y2 = -h cos(alpha) + (r + w) sin(alpha), z2 = h sin(alpha) + (r + w) cos(alpha).

Amplitudes depend on the eigenvector's scaling (as the thesis warns for Figure 4.23);
two scalings are offered, see :func:`blade_deformation`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .mbc import mbc_matrix

__all__ = ["BladeDeformation", "blade_deformation", "whirl_mode_deformation"]


@dataclass(frozen=True)
class BladeDeformation:
    """Deformed blades of one mode at one instant.

    Attributes
    ----------
    t_s : instant [s]; alpha_rad (N,) blade azimuths at t
    r_m (n_r,) radial stations [m]
    h_m, w_m, v_m, theta_t_rad (N, n_r): in-plane bending, traction, out-of-plane bending [m]
        and torsion [rad] of each blade in its rotating frame R_bn
    x2_m, y2_m, z2_m (N, n_r): deformed elastic axis in R2 (eq. 3.156) [m]; the undeformed
        blade is x2 = 0, y2 = r sin(alpha), z2 = r cos(alpha)
    theta_rad, psi_rad : pylon pitch and yaw of the same motion at t
    scale : the factor applied to the eigenvector (see ``normalise``)
    """

    t_s: float
    alpha_rad: np.ndarray
    r_m: np.ndarray
    h_m: np.ndarray
    w_m: np.ndarray
    v_m: np.ndarray
    theta_t_rad: np.ndarray
    x2_m: np.ndarray
    y2_m: np.ndarray
    z2_m: np.ndarray
    theta_rad: float
    psi_rad: float
    scale: float


def blade_deformation(model, eigenvalue: complex, shape: np.ndarray, omega_rad_s: float, t_s: float = 0.0,
                      r_m=None, normalise: str = "pylon", azimuth: float = 0.0) -> BladeDeformation:
    """Deformation of the blades in a mode of a :class:`~.flexible.FlexibleBladeModel`.

    Parameters
    ----------
    model : the flexible model the eigenvector belongs to
    eigenvalue : lambda [1/s] (either member of a conjugate pair)
    shape : the displacement part of the right eigenvector (n_dof,) in multi-blade
        coordinates, or the whole state vector [xi'; xi] (2 n_dof,)
    omega_rad_s : rotor speed Omega [rad/s] the model was evaluated at
    t_s : instant [s]
    r_m : radial stations for the output (default: 41 points root to tip)
    normalise : "pylon" -- scale so that max(|theta|, |psi|) = 1 rad (deformations in m per rad of
        pylon whirl); "blade" -- so that the largest |h|, |w|, |v| over the blades and the
        stations, over the rotor revolution from t_s, is 1 (the thesis's Figure 4.23 normalisation); "none"
    azimuth : the azimuth at which the model's matrices were assembled (default 0)
    """
    nd = model.n_dof
    phi = np.asarray(shape, dtype=complex).ravel()
    if phi.size == 2 * nd:
        phi = phi[nd:]
    if phi.size != nd:
        raise ValueError(f"shape must have n_dof = {nd} (or 2 n_dof) components, got {phi.size}")
    lam = complex(eigenvalue)
    bs = model.blade
    sh = bs.shapes
    N, nb = model.n_blades, bs.n_per_blade
    if r_m is None:
        r_m = np.linspace(sh.r0, sh.R, 41)
    r = np.asarray(r_m, dtype=float)
    fields = sh.at(r)
    sl = sh.slices()

    def state(t: float):
        xi = np.real(phi * np.exp(lam * t))
        a = azimuth + omega_rad_s * t
        y = mbc_matrix(N, nb, 2, a) @ xi                           # eq. 3.152
        blades = y[: N * nb].reshape(N, nb)
        out = {f: blades[:, sl[f]] @ fields[f].phi.T for f in ("h", "w", "v", "t")}   # eq. 3.10-3.13
        return out, y[-2], y[-1]

    scale = 1.0
    if normalise == "pylon":
        s = max(abs(phi[model.theta_index]), abs(phi[model.psi_index]))
        scale = 1.0 / s if s > 0 else 1.0
    elif normalise == "blade":
        # largest bending/traction amplitude over the rotor revolution starting at t_s
        period = 2 * np.pi / omega_rad_s if omega_rad_s > 0 else 1.0
        peak = 0.0
        for tt in float(t_s) + np.linspace(0.0, period, 37):
            xi = np.real(phi * np.exp(lam * tt))
            y = mbc_matrix(N, nb, 2, azimuth + omega_rad_s * tt) @ xi
            bl = y[: N * nb].reshape(N, nb)
            for f in ("h", "w", "v"):
                peak = max(peak, float(np.max(np.abs(bl[:, sl[f]] @ fields[f].phi.T))) if sh.counts[f] else 0.0)
        scale = 1.0 / peak if peak > 0 else 1.0
    elif normalise != "none":
        raise ValueError(f"normalise must be 'pylon', 'blade' or 'none', got {normalise!r}")
    phi = phi * scale
    d, th, ps = state(float(t_s))
    alpha = azimuth + omega_rad_s * t_s + 2 * np.pi * np.arange(N) / N         # eq. 3.26
    ca, sa = np.cos(alpha)[:, None], np.sin(alpha)[:, None]
    h, w, v = d["h"], d["w"], d["v"]
    x2 = -v                                                                      # eq. 3.156
    y2 = -h * ca + (r[None, :] + w) * sa
    z2 = h * sa + (r[None, :] + w) * ca
    return BladeDeformation(float(t_s), alpha, r, h, w, v, d["t"], x2, y2, z2, float(th), float(ps), float(scale))


def whirl_mode_deformation(model, v_m_s: float, omega_rad_s: float, which: str = "backward", t_s: float = 0.0,
                           r_m=None, normalise: str = "blade") -> BladeDeformation:
    """Blade deformation of the backward or forward whirl mode of a flexible model at one airspeed.

    ``model`` is the :func:`~.model.build_model` view of a flexible rig; the whirl modes are picked
    as in :func:`~.predict.predict` (the two oscillatory modes with the largest pylon share of
    the kinetic-energy norm; backward has the larger phase Delta, Section 3.5).
    """
    from .eigen import eigen
    from .modes import select_whirl_modes

    if which not in ("backward", "forward"):
        raise ValueError(f"which must be 'backward' or 'forward', got {which!r}")
    core = getattr(model, "core", model)
    if not hasattr(core, "blade"):
        raise ValueError("blade deformation needs the flexible-blade model (shape functions > 0)")
    ss = model.state_space(v_m_s, omega_rad_s)
    sol = eigen(ss.A)
    b, f = select_whirl_modes(sol, ss.system.M, ss.n_dof, model.theta_index, model.psi_index,
                              getattr(model, "pylon_indices", None))
    j = b if which == "backward" else f
    return blade_deformation(core, sol.eigenvalues[j], sol.right[:, j], omega_rad_s, t_s, r_m, normalise)
