"""Blade element momentum theory: steady induced velocities, thrust and torque
(thesis Section 3.2, eq. 3.118-3.126; Appendix A eq. A.4-A.6, A.8).

Solution method
---------------
The thesis solves the two-variable system 3.122 for (V_a, V_t) with several
initial guesses (Algorithm 1) and keeps the best. That can fail silently. We
use Ning's one-variable formulation instead (A. Ning, "A simple solution
method for the blade element momentum equations with guaranteed
convergence", Wind Energy 17, 2014; the method of CCBlade): for an inflow
angle phi the blade element gives Cl, Cd, the momentum balance gives the
induction factors a, a', and the residual

    R(phi) = sin(phi) / (V + V_a) - cos(phi) / (Omega r - V_t)            (1)

vanishes exactly when phi is consistent with the velocity triangle
phi_0 = atan((V + V_a) / (Omega r - V_t)) (eq. 3.123). R is continuous
through the singular loading k = 1 (a -> infinity), so a sign change on a
bracket always holds a root, and a bracketing solver always finds it.

Steps, per station (vectorised over all stations at once):

1. bracket search: R on a grid of phi over the physical bracket
   (0, pi/2] first (propeller state, V >= 0), then (-pi/2, 0), (pi/2, pi),
   (-pi, -pi/2) as CCBlade does, from the end nearest phi = 0 (or pi/2);
2. root: Chandrupatla's bracketing method (the vectorised sibling of Brent's
   method, same guarantee: it never leaves the bracket), to 1e-12 rad;
   stations the vectorised pass leaves unconverged are re-solved with
   ``scipy.optimize.brentq``; a "root" where |R| stays large (a pole) is rejected;
3. Reynolds and Mach numbers: first from the velocity without induction (as
   CCBlade), then once more from the solved u_0 (eq. A.4), and the stations
   re-solved with those.

Momentum balance in propeller form (eq. 3.122 with the Prandtl factor F):
k = sigma' c_n / (4 F sin^2 phi), k' = sigma' c_t / (4 F sin phi cos phi),
sigma' = N c / (2 pi r), c_n = Cl cos phi - Cd sin phi, c_t = Cl sin phi + Cd cos phi;
a = V_a / V = k / (1 - k) (momentum region), a' = V_t / (Omega r) = k' / (1 + k').
In the windmill-brake region (turbine-frame k > 2/3) Buhl's empirical
correction replaces the momentum result, as CCBlade.
Static thrust (V = 0, Ning's special case): R_0(phi) = sin(phi)|sin(phi)| - sigma' c_n / (4 F),
then V_t from a' as above (CCBlade sets V_t = 0 there; we keep the swirl) and
V_a = (Omega r - V_t) tan(phi).

Conventions and decisions
-------------------------
* Signs as eq. 3.118/3.123: u_P = V + V_a, u_T = Omega r - V_t; V_a > 0
  accelerates the flow through the disc, V_t > 0 is the swirl left behind.
* Angle of attack from the reference line: alpha = gamma - phi_0 (gamma the
  chord-line blade angle, :mod:`~whirlrig.predictions.geometry`).
* ``SteadyInflow.alpha_eff_rad`` is the angle from zero lift *consistent with
  the polar's Cl and the local slope a_0*: alpha_eff = Cl / (a_0 C_compr), i.e.
  gamma - phi_0 - alpha_0 with alpha_0 = alpha - Cl/a_0 the zero-lift angle of
  the tangent to the polar at the operating point. Then
  a_l alpha_eff = C_3D C_compr Cl exactly, and the steady forces of eq. A.8
  reproduce the polar's lift (times C_3D) while their derivatives use the
  local slope. For a linear airfoil alpha_0 is its zero-lift angle. Consumers
  should use the product a_l alpha_eff; |a_0| is floored at 1e-3 /rad (sign
  kept) so alpha_eff stays finite near stall.
* C_3D (eq. A.5-A.6) is **not** applied inside the BEMT. The momentum balance
  already computes the induced velocity of the blade's own wake; C_3D, a
  lifting-line factor for an isolated elliptic wing, models that same
  downwash, so using both would count it twice. (Table D.2 agrees: with
  C_3D = 0.77 on Cl in the BEMT the thrust at rest falls 33 % short of APC's,
  instead of 10 %.)
  C_3D enters ``lift_slope_1_rad`` = a_0 C_3D C_compr, for the aerodynamic matrices.
* Compressibility: C_compr = 1/sqrt(1 - M^2) (Prandtl-Glauert) on Cl and Cm
  when M > 0.3 and the rig's ``aero.compressibility`` is on; 1 otherwise.
* Thesis treatment of the root and tip (Section 3.2.2): the BEMT is solved
  only between r_min = ``r_min_fraction`` R and r_max = ``r_max_fraction`` R
  (both ends included as stations); V_a and V_t below r_min (above r_max)
  are held at their values at r_min (r_max). The loads are integrated over
  the whole blade, r0 to R.
* Thrust T = N int f_z dr and torque Q = N int r f_x dr with the section
  forces of eq. A.8 (per unit length): f_z = q c (Cl cos phi - Cd sin phi)
  out of plane, f_x = q c (Cl sin phi + Cd cos phi) in plane, q = rho u_0^2/2;
  Gauss-Legendre quadrature with ``n_quad`` nodes.
* No station fails silently: stations without a root are listed in
  ``BemtResult.failed_r_m``, flagged False in ``SteadyInflow.converged``, and
  their induced velocities interpolated from the converged neighbours;
  ``strict=True`` raises :class:`~whirlrig.base.errors.ModelError` instead.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from ..base.errors import ModelError
from .geometry import Rotor, finite_blade_correction, gauss_stations
from .sections import SteadyInflow

__all__ = ["OperatingPoint", "BemtResult", "Performance", "solve_bemt", "propeller_performance",
           "options_from_rig", "operating_point_from_rig", "inflow_function", "compressibility_factor"]

_EPS_PHI = 1e-6          # CCBlade's epsilon at the bracket ends [rad]
_N_GRID = 24             # bracket-search grid points per quadrant
_XTOL = 1e-12            # root tolerance on phi [rad]
_V_ZERO = 1e-6           # |V| below this: static case [m/s]
_A0_FLOOR = 1e-3         # |a_0| floor for alpha_eff [1/rad]


@dataclass(frozen=True)
class OperatingPoint:
    """Free stream and rotor speed.

    Attributes
    ----------
    v_m_s : free-stream speed V along the shaft, towards the propeller [m/s]
    omega_rad_s : rotor speed Omega >= 0 [rad/s]
    density_kg_m3 : air density rho_a [kg/m3]
    speed_of_sound_m_s : for the section Mach number [m/s]
    kinematic_viscosity_m2_s : for the section Reynolds number [m2/s]
    """

    v_m_s: float
    omega_rad_s: float
    density_kg_m3: float = 1.225
    speed_of_sound_m_s: float = 340.3
    kinematic_viscosity_m2_s: float = 1.46e-5


@dataclass(frozen=True)
class BemtResult:
    """Output of :func:`solve_bemt`.

    Attributes
    ----------
    inflow : steady section aerodynamics at the requested stations
    thrust_N : T = N int f_z dr over the blade [N]
    torque_Nm : Q = N int r f_x dr [N.m]
    power_W : P = Q Omega [W]
    failed_r_m : radii [m] of the BEMT stations without a root (empty when all converged)
    converged : True when every BEMT station converged
    warnings : clamped polar look-ups and other approximations, in words
    """

    inflow: SteadyInflow
    thrust_N: float
    torque_Nm: float
    power_W: float
    failed_r_m: tuple
    converged: bool
    warnings: tuple


@dataclass(frozen=True)
class Performance:
    """Propeller performance against airspeed (:func:`propeller_performance`).

    c_t = T / (rho n^2 D^4), c_p = P / (rho n^3 D^5), n in rev/s (APC's and Table D.2's definition).
    """

    v_m_s: np.ndarray
    thrust_N: np.ndarray
    torque_Nm: np.ndarray
    power_W: np.ndarray
    ct: np.ndarray
    cp: np.ndarray
    converged: np.ndarray
    rpm: float
    warnings: tuple


def compressibility_factor(mach, enabled: bool = True) -> np.ndarray:
    """C_compr of eq. A.5: Prandtl-Glauert 1/sqrt(1 - M^2) above M = 0.3, else 1 (M capped at 0.95)."""
    m = np.asarray(mach, dtype=float)
    if not enabled:
        return np.ones(m.shape)
    mc = np.minimum(m, 0.95)
    return np.where(m > 0.3, 1.0 / np.sqrt(1.0 - mc**2), 1.0)


def options_from_rig(rig) -> dict:
    """The keyword arguments of :func:`solve_bemt` from a rig's ``aero`` section."""
    a = rig.aero
    return dict(tip_loss=bool(a.tip_loss), hub_loss=bool(a.hub_loss), r_min_fraction=float(a.bemt_r_min_fraction),
                r_max_fraction=float(a.bemt_r_max_fraction), induced=a.induced_velocity == "bemt",
                compressibility=bool(a.compressibility))


def operating_point_from_rig(rig, v_m_s: float, omega_rad_s: float) -> OperatingPoint:
    air = rig.air
    return OperatingPoint(float(v_m_s), float(omega_rad_s), float(air.density_kg_m3), float(air.speed_of_sound_m_s),
                          float(air.kinematic_viscosity_m2_s))


# --------------------------------------------------------------------------------------
# the residual (one labelled block per step)
# --------------------------------------------------------------------------------------
class _Stations:
    """Per-station constants of one BEMT solve (arrays of equal length)."""

    def __init__(self, r, chord, gamma, n_blades, R, r_hub, V, omega, airfoil, tip, hub):
        self.r, self.c, self.g = r, chord, gamma
        with np.errstate(divide="ignore"):
            self.sig = n_blades * chord / (2.0 * np.pi * r)  # local solidity sigma' (r = 0 never solved)
        self.N, self.R, self.rh = n_blades, R, r_hub
        self.V, self.om = V, omega
        self.af = airfoil
        self.cl_cd = getattr(airfoil, "cl_cd", None)
        self.tip, self.hub = tip, hub
        self.static = abs(V) < _V_ZERO
        self.re = None                                        # set per pass
        self.cc = None                                        # C_compr per station

    def loads(self, phi, i):
        """Section coefficients at inflow angle phi for stations i."""
        # angle of attack from the reference line (eq. 3.124 without alpha_0)
        alpha = self.g[i] - phi
        # airfoil look-up at the pass's Reynolds number, compressibility on Cl
        if self.cl_cd is not None:
            cl, cd = self.cl_cd(alpha, self.re[i])
        else:
            cl, cd, _ = self.af.coefficients(alpha, self.re[i])
        cl = cl * self.cc[i]
        s, c = np.sin(phi), np.cos(phi)
        # normal (thrust) and tangential (torque) force coefficients (eq. 3.120-3.121)
        cn = cl * c - cd * s
        ct = cl * s + cd * c
        # Prandtl tip and hub loss (optional)
        F = np.ones_like(phi)
        abs_s = np.maximum(np.abs(s), 1e-12)
        if self.tip:
            F = F * (2.0 / np.pi) * np.arccos(np.exp(-0.5 * self.N * (self.R - self.r[i]) / (self.r[i] * abs_s)))
        if self.hub and self.rh > 0:
            F = F * (2.0 / np.pi) * np.arccos(np.exp(-0.5 * self.N * (self.r[i] - self.rh) / (self.rh * abs_s)))
        return s, c, cn, ct, F

    def induction(self, phi, i):
        """(residual, V_a, V_t) at inflow angle phi for stations i (module notes, eq. (1))."""
        s, c, cn, ct, F = self.loads(phi, i)
        sig = self.sig[i]
        wr = self.om * self.r[i]
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            kp = sig * ct / (4.0 * F * s * c)
            # tangential induction a' = k' / (1 + k') (momentum of the swirl)
            ap = kp / (1.0 + kp)
            bad = np.abs(1.0 + kp) < 1e-6                    # state of Omega r = 0: any nonzero residual
            Vt = ap * wr
            if self.static:
                # Ning's V = 0 case: the axial balance fixes phi alone
                res = s * np.abs(s) - sig * cn / (4.0 * F)
                Va = (wr - Vt) * np.tan(phi)
            else:
                k = sig * cn / (4.0 * F * s * s)
                # turbine-frame loading (CCBlade: V -> -V, phi -> -phi, then its phi < 0 flip)
                kt = np.where(phi > 0, -k, k)
                bad |= np.abs(kt + 1.0) < 1e-6               # state of V = 0: any nonzero residual
                at_mom = kt / (1.0 + kt)
                # Buhl's empirical high-loading correction (turbine-frame k > 2/3)
                g1 = 2.0 * F * kt - (10.0 / 9.0 - F)
                g2 = np.maximum(2.0 * F * kt - (4.0 / 3.0 - F) * F, 0.0)
                g3 = 2.0 * F * kt - (25.0 / 9.0 - 2.0 * F)
                at_emp = np.where(np.abs(g3) < 1e-6, 1.0 - 1.0 / (2.0 * np.sqrt(g2)), (g1 - np.sqrt(g2)) / g3)
                at = np.where(kt <= 2.0 / 3.0, at_mom, at_emp)
                Va = -at * self.V                             # u = a_t V_x with V_x = -V
                res = s / (self.V + Va) - c / (wr - Vt)
            res = np.where(bad, 1.0, res)
        return res, Va, Vt

    def residual(self, phi, i):
        return self.induction(phi, i)[0]


def _quadrants(V: float, gamma: np.ndarray):
    """Per-station bracket order (lo, hi) arrays, searched from lo towards hi (CCBlade's order)."""
    e, h = _EPS_PHI, 0.5 * np.pi
    q_prop = (e, h)            # propeller state
    q_neg = (-e, -h)           # negative inflow (windmilling, reversed flow)
    q_hi = (h, np.pi - e)
    q_lo = (-h, -np.pi + e)
    if abs(V) < _V_ZERO:
        # static case: CCBlade's order depends on the sign of the blade angle
        pos = gamma >= 0
        return [(np.where(pos, qa[0], qb[0]), np.where(pos, qa[1], qb[1]))
                for qa, qb in ((q_prop, q_neg), (q_neg, q_prop))]
    seq = (q_prop, q_neg, q_hi, q_lo) if V > 0 else (q_neg, q_prop, q_lo, q_hi)
    n = len(gamma)
    return [(np.full(n, q[0]), np.full(n, q[1])) for q in seq]


def _chandrupatla(f, idx, a, b, fa, fb, xtol=_XTOL, maxiter=80):
    """Vectorised Chandrupatla bracketing root finder; returns (x, converged mask)."""
    c, fc = a.copy(), fa.copy()
    t = np.full(a.shape, 0.5)
    x = np.where(np.abs(fa) < np.abs(fb), a, b)
    done = np.zeros(a.shape, dtype=bool)
    for _ in range(maxiter):
        act = ~done
        if not act.any():
            break
        ia = np.nonzero(act)[0]
        xt = a[ia] + t[ia] * (b[ia] - a[ia])
        ft = f(xt, idx[ia])
        same = np.sign(ft) == np.sign(fa[ia])
        c[ia] = np.where(same, a[ia], b[ia])
        fc[ia] = np.where(same, fa[ia], fb[ia])
        b[ia] = np.where(same, b[ia], a[ia])
        fb[ia] = np.where(same, fb[ia], fa[ia])
        a[ia], fa[ia] = xt, ft
        use_a = np.abs(fa[ia]) < np.abs(fb[ia])
        xm = np.where(use_a, a[ia], b[ia])
        fm = np.where(use_a, fa[ia], fb[ia])
        x[ia] = xm
        tol = 4.0 * np.finfo(float).eps * np.abs(xm) + 0.5 * xtol
        with np.errstate(divide="ignore", invalid="ignore"):
            tl = tol / np.abs(b[ia] - c[ia])
            stop = (tl > 0.5) | (fm == 0) | ~np.isfinite(tl)
            xi = (a[ia] - b[ia]) / (c[ia] - b[ia])
            ph = (fa[ia] - fb[ia]) / (fc[ia] - fb[ia])
            iqi = (ph**2 < xi) & ((1.0 - ph) ** 2 < 1.0 - xi)
            tn = (fa[ia] / (fb[ia] - fa[ia]) * fc[ia] / (fb[ia] - fc[ia])
                  + (c[ia] - a[ia]) / (b[ia] - a[ia]) * fa[ia] / (fc[ia] - fa[ia]) * fb[ia] / (fc[ia] - fb[ia]))
        tn = np.where(iqi & np.isfinite(tn), tn, 0.5)
        t[ia] = np.clip(tn, np.minimum(tl, 0.5), 1.0 - np.minimum(tl, 0.5))
        done[ia] = stop
    return x, done


def _accept(st, idx_rows, x, conv):
    """Reject poles: a true root has a small residual compared with the terms of eq. (1)."""
    fr = st.residual(x, idx_rows)
    if st.static:
        scale = 1.0                      # R_0 is dimensionless
    else:
        scale = 1.0 / abs(st.V) + 1.0 / np.maximum(st.om * st.r[idx_rows], 1e-3)
    return conv & np.isfinite(fr) & (np.abs(fr) <= 1e-6 * scale)


def _solve_phi(st: _Stations, idx: np.ndarray, guess: np.ndarray | None = None):
    """Inflow angle at stations idx; returns (phi, ok).

    ``guess`` (previous pass) is tried first on a narrow bracket around it;
    stations whose narrow bracket holds no sign change get the full search.
    """
    n = len(idx)
    phi = np.full(n, np.nan)
    ok = np.zeros(n, dtype=bool)
    todo = np.arange(n)
    if guess is not None:
        g = np.asarray(guess, dtype=float)
        use = np.nonzero(np.isfinite(g))[0]
        if len(use):
            d = 0.02
            a = g[use] - d
            b = g[use] + d
            fa = st.residual(a, idx[use])
            fb = st.residual(b, idx[use])
            sc = np.isfinite(fa) & np.isfinite(fb) & (np.sign(fa) * np.sign(fb) <= 0)
            rows = use[sc]
            if len(rows):
                x, conv = _chandrupatla(st.residual, idx[rows], a[sc].copy(), b[sc].copy(), fa[sc].copy(),
                                        fb[sc].copy())
                good = _accept(st, idx[rows], x, conv)
                phi[rows[good]] = x[good]
                ok[rows[good]] = True
                todo = np.setdiff1d(todo, rows[good])
    s_grid = np.linspace(0.0, 1.0, _N_GRID)
    for lo_all, hi_all in _quadrants(st.V, st.g[idx]):
        if len(todo) == 0:
            break
        lo, hi = lo_all[todo], hi_all[todo]
        grid = lo[:, None] + (hi - lo)[:, None] * s_grid[None, :]            # (m, n_grid)
        ii = np.repeat(idx[todo][:, None], _N_GRID, axis=1)
        fg = st.residual(grid.ravel(), ii.ravel()).reshape(grid.shape)
        fg = np.where(np.isfinite(fg), fg, np.nan)
        change = (np.sign(fg[:, :-1]) * np.sign(fg[:, 1:]) <= 0) & np.isfinite(fg[:, :-1]) & np.isfinite(fg[:, 1:])
        has = change.any(axis=1)
        first = np.argmax(change, axis=1)
        rows = np.nonzero(has)[0]
        if len(rows):
            k = first[rows]
            a = grid[rows, k].copy()
            b = grid[rows, k + 1].copy()
            fa = fg[rows, k].copy()
            fb = fg[rows, k + 1].copy()
            x, conv = _chandrupatla(st.residual, idx[todo][rows], a, b, fa, fb)
            # stragglers: scalar Brent on their bracket
            for j in np.nonzero(~conv)[0]:
                ij = idx[todo][rows][j]
                g = lambda p, ij=ij: float(st.residual(np.array([p]), np.array([ij]))[0])
                try:
                    x[j] = brentq(g, grid[rows[j], k[j]], grid[rows[j], k[j] + 1], xtol=_XTOL, maxiter=200)
                    conv[j] = True
                except (ValueError, RuntimeError):
                    conv[j] = False
            good = _accept(st, idx[todo][rows], x, conv)
            sel = todo[rows[good]]
            phi[sel] = x[good]
            ok[sel] = True
            todo = np.setdiff1d(todo, sel)
    return phi, ok


# --------------------------------------------------------------------------------------
# public API
# --------------------------------------------------------------------------------------
def solve_bemt(rotor: Rotor, op: OperatingPoint, r_m=None, tip_loss: bool = False, hub_loss: bool = False,
               r_min_fraction: float = 0.3, r_max_fraction: float = 0.98, induced: bool = True,
               compressibility: bool = True, n_quad: int = 48, strict: bool = False) -> BemtResult:
    """Steady BEMT inflow at stations ``r_m`` and the propeller's thrust and torque.

    Parameters
    ----------
    rotor : the propeller (:func:`~whirlrig.predictions.geometry.rotor_from_rig`)
    op : operating point (V [m/s], Omega [rad/s], air)
    r_m : stations [m] where the inflow is returned (r0 <= r <= R); default the
        ``n_quad`` Gauss nodes of the blade
    tip_loss, hub_loss : Prandtl's tip/hub loss factor in the momentum balance (thesis: off)
    r_min_fraction, r_max_fraction : BEMT solved between these fractions of R only (thesis 0.3, 0.98)
    induced : False for V_a = V_t = 0 (rig ``aero.induced_velocity: none``)
    compressibility : Prandtl-Glauert above M = 0.3 (eq. A.5)
    n_quad : Gauss-Legendre nodes for the thrust and torque integrals
    strict : raise ModelError if a station has no root

    Returns
    -------
    BemtResult
    """
    V = float(op.v_m_s)
    om = float(op.omega_rad_s)
    if not (math.isfinite(V) and math.isfinite(om)) or om < 0:
        raise ValueError(f"operating point needs a finite V and Omega >= 0 rad/s; got V={V}, Omega={om}")
    R, r0, N = rotor.radius_m, rotor.r_root_m, rotor.n_blades
    key = ("gauss", int(n_quad))
    if key not in rotor._interp:          # per-rotor memo of the quadrature (pure)
        rotor._interp[key] = gauss_stations(r0, R, n_quad)
    rq, wq = rotor._interp[key]
    r_user = rq if r_m is None else rotor._check_r(np.atleast_1d(np.asarray(r_m, dtype=float)))
    r_lo = max(r_min_fraction * R, r0)
    r_hi = min(r_max_fraction * R, R)
    if not r_hi >= r_lo:
        raise ValueError(f"BEMT range empty: r_min {r_lo:g} m > r_max {r_hi:g} m")
    # all stations of this solve: requested, quadrature, and the two ends of the BEMT range
    r_all = np.unique(np.concatenate([r_user, rq, [r_lo, r_hi]]))
    chord = rotor.chord(r_all)
    gamma = rotor.twist_at(r_all, V, om)
    nu, a_snd = op.kinematic_viscosity_m2_s, op.speed_of_sound_m_s
    warnings: list[str] = []
    Va = np.zeros_like(r_all)
    Vt = np.zeros_like(r_all)
    ok_all = np.ones(r_all.shape, dtype=bool)
    failed: tuple = ()
    solve_mask = (r_all >= r_lo - 1e-12) & (r_all <= r_hi + 1e-12)

    if induced and om > 0:
        idx = np.nonzero(solve_mask)[0]
        st = _Stations(r_all, chord, gamma, N, R, r0, V, om, rotor.airfoil, tip_loss, hub_loss)
        # pass 1: Re and Mach without induction (as CCBlade); pass 2: from the solved u_0 (eq. A.4)
        u0 = np.hypot(V, om * r_all)
        guess = None
        for _ in range(2):
            st.re = u0 * chord / nu
            st.cc = compressibility_factor(u0 / a_snd, compressibility)
            phi_s, ok = _solve_phi(st, idx, guess)
            _, va_i, vt_i = st.induction(np.where(ok, phi_s, 0.5), idx)
            Va = np.zeros_like(r_all)
            Vt = np.zeros_like(r_all)
            Va[idx] = np.where(ok, va_i, 0.0)
            Vt[idx] = np.where(ok, vt_i, 0.0)
            u0 = u0.copy()
            u0[idx] = np.where(ok, np.hypot(V + Va[idx], om * r_all[idx] - Vt[idx]), u0[idx])
            guess = np.where(ok, phi_s, np.nan)
        ok_all = np.ones(r_all.shape, dtype=bool)
        ok_all[idx] = ok
        if not ok.all():
            bad_r = r_all[idx][~ok]
            failed = tuple(float(x) for x in bad_r)
            msg = (f"BEMT found no root at {len(bad_r)} of {len(idx)} stations (r = "
                   + ", ".join(f"{x:.4f}" for x in bad_r[:8]) + (" ..." if len(bad_r) > 8 else "")
                   + f" m) at V = {V:g} m/s, Omega = {om:g} rad/s")
            if strict:
                raise ModelError(msg)
            good = idx[ok]
            if len(good):
                # interpolate the induced velocities of failed stations from converged neighbours
                Va[idx[~ok]] = np.interp(r_all[idx[~ok]], r_all[good], Va[good])
                Vt[idx[~ok]] = np.interp(r_all[idx[~ok]], r_all[good], Vt[good])
            warnings.append(msg + "; their induced velocities are interpolated from converged neighbours"
                            if len(good) else msg + "; induced velocities set to 0")
        # thesis Section 3.2.2: hold V_a, V_t outside [r_min, r_max] at the end values
        i_lo = int(np.searchsorted(r_all, r_lo - 1e-12))
        i_hi = int(np.searchsorted(r_all, r_hi + 1e-12)) - 1
        below = r_all < r_lo - 1e-12
        above = r_all > r_hi + 1e-12
        Va[below], Vt[below], ok_all[below] = Va[i_lo], Vt[i_lo], ok_all[i_lo]
        Va[above], Vt[above], ok_all[above] = Va[i_hi], Vt[i_hi], ok_all[i_hi]
    elif induced and om == 0 and V != 0:
        warnings.append("rotor not turning (Omega = 0): no momentum balance, V_a = V_t = 0 (blade element only)")

    # -- steady section aerodynamics at every station (eq. 3.118, 3.123, 3.124, A.4-A.6) ---------------
    sec = _sections(rotor, r_all, chord, gamma, V, om, Va, Vt, op, compressibility)
    _clamp_warnings(rotor.airfoil, r_all, sec, warnings)

    # -- loads: thrust and torque by Gauss quadrature (eq. A.8 f_z, f_x) --------------------------------
    iq = np.searchsorted(r_all, rq)
    q = 0.5 * op.density_kg_m3 * sec["u0"][iq] ** 2 * chord[iq]
    s, c = np.sin(sec["phi"][iq]), np.cos(sec["phi"][iq])
    fz = q * (sec["cl"][iq] * c - sec["cd"][iq] * s)
    fx = q * (sec["cl"][iq] * s + sec["cd"][iq] * c)
    T = float(N * np.sum(wq * fz))
    Q = float(N * np.sum(wq * rq * fx))

    iu = np.searchsorted(r_all, r_user)
    inflow = SteadyInflow(
        r_m=r_user.copy(), u_p_m_s=V + Va[iu], u_t_m_s=om * r_user - Vt[iu], phi_rad=sec["phi"][iu],
        alpha_eff_rad=sec["alpha_eff"][iu], lift_slope_1_rad=sec["a_l"][iu], cl=sec["cl"][iu], cd=sec["cd"][iu],
        cm=sec["cm"][iu], chord_m=chord[iu], reynolds=sec["re"][iu], mach=sec["mach"][iu],
        axial_induced_m_s=Va[iu], tangential_induced_m_s=Vt[iu], converged=ok_all[iu].copy(),
        free_stream_m_s=V, rotor_speed_rad_s=om, density_kg_m3=float(op.density_kg_m3))
    return BemtResult(inflow=inflow, thrust_N=T, torque_Nm=Q, power_W=Q * om, failed_r_m=failed,
                      converged=len(failed) == 0, warnings=tuple(warnings))


def _sections(rotor, r, chord, gamma, V, om, Va, Vt, op, compressibility) -> dict:
    uP = V + Va
    uT = om * r - Vt
    phi = np.arctan2(uP, uT)                                  # eq. 3.123
    u0 = np.hypot(uP, uT)                                     # eq. 3.118
    re = u0 * chord / op.kinematic_viscosity_m2_s
    mach = u0 / op.speed_of_sound_m_s
    alpha = gamma - phi                                       # eq. 3.124, from the reference line
    cl, cd, cm = rotor.airfoil.coefficients(alpha, re)
    cc = compressibility_factor(mach, compressibility)
    a0 = rotor.airfoil.lift_slope(alpha, re)
    a0s = np.where(np.abs(a0) < _A0_FLOOR, np.where(a0 < 0, -_A0_FLOOR, _A0_FLOOR), a0)
    alpha_eff = cl / a0s                                      # Cl/a0-consistent angle from zero lift
    c3d = finite_blade_correction(rotor.aspect_ratio, mach) if rotor.c3d is None else np.full(r.shape, rotor.c3d)
    return dict(phi=phi, u0=u0, re=re, mach=mach, alpha=alpha, cl=cl * cc, cd=cd, cm=cm * cc,
                a_l=a0s * c3d * cc, alpha_eff=alpha_eff)


def _clamp_warnings(airfoil, r, sec, warnings) -> None:
    for what, fn, val, unit in (("Reynolds number", "re_clamped", sec["re"], None),
                                ("angle of attack", "alpha_clamped", sec["alpha"], "deg")):
        f = getattr(airfoil, fn, None)
        if f is None:
            continue
        m = f(val)
        if m.any():
            if unit == "deg":
                lo, hi = (math.degrees(x) for x in airfoil.alpha_range_rad())
                rng = f"{lo:g} to {hi:g} deg"
                got = f"{math.degrees(float(val[m].min())):.1f} to {math.degrees(float(val[m].max())):.1f} deg"
            else:
                lo, hi = airfoil.re_range()
                rng = f"{lo:.3g} to {hi:.3g}"
                got = f"{float(val[m].min()):.3g} to {float(val[m].max()):.3g}"
            warnings.append(f"{what} outside the polar's {rng} at {int(m.sum())} of {len(r)} stations "
                            f"(r = {float(r[m].min()):.4f}-{float(r[m].max()):.4f} m, {got}): "
                            "coefficients clamped to the table edge")


def propeller_performance(rotor: Rotor, v_m_s, omega_rad_s: float, density_kg_m3: float = 1.225,
                          speed_of_sound_m_s: float = 340.3, kinematic_viscosity_m2_s: float = 1.46e-5,
                          **bemt_options) -> Performance:
    """Thrust, torque and power against airspeed at one rotor speed.

    Parameters
    ----------
    rotor : the propeller
    v_m_s : airspeeds [m/s]
    omega_rad_s : rotor speed [rad/s]
    density_kg_m3, speed_of_sound_m_s, kinematic_viscosity_m2_s : air
    **bemt_options : passed to :func:`solve_bemt` (tip_loss, hub_loss, r_min_fraction,
        r_max_fraction, induced, compressibility, n_quad, strict)
    """
    v = np.atleast_1d(np.asarray(v_m_s, dtype=float))
    T, Q, conv, warns = [], [], [], []
    for vi in v:
        res = solve_bemt(rotor, OperatingPoint(float(vi), float(omega_rad_s), density_kg_m3, speed_of_sound_m_s,
                                               kinematic_viscosity_m2_s), None, **bemt_options)
        T.append(res.thrust_N)
        Q.append(res.torque_Nm)
        conv.append(res.converged)
        warns.extend(f"V = {vi:g} m/s: {w}" for w in res.warnings)
    T, Q = np.array(T), np.array(Q)
    P = Q * omega_rad_s
    n = omega_rad_s / (2 * np.pi)
    D = 2 * rotor.radius_m
    with np.errstate(divide="ignore", invalid="ignore"):
        ct = T / (density_kg_m3 * n**2 * D**4) if n > 0 else np.full(T.shape, np.nan)
        cp = P / (density_kg_m3 * n**3 * D**5) if n > 0 else np.full(T.shape, np.nan)
    return Performance(v_m_s=v, thrust_N=T, torque_Nm=Q, power_W=P, ct=ct, cp=cp, converged=np.array(conv),
                       rpm=omega_rad_s * 60 / (2 * np.pi), warnings=tuple(warns))


def inflow_function(rig, rotor, stations):
    """``inflow(v_m_s, omega_rad_s)``: the BEMT induced velocities at ``stations`` for the rig's aero options."""

    options = options_from_rig(rig)

    def inflow(v_m_s: float, omega_rad_s: float):
        return solve_bemt(rotor, operating_point_from_rig(rig, v_m_s, omega_rad_s), stations, **options).inflow

    return inflow
