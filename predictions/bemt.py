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

__all__ = ["OperatingPoint", "BemtResult", "Performance", "solve_bemt", "solve_bemt_many", "propeller_performance",
           "InflowFunction",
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
    """Per-entry constants of one BEMT solve.

    An entry is one (operating point, station) pair: a sweep's speeds are solved together
    by giving each entry its own free stream ``V`` and rotor speed ``omega`` (scalars are
    broadcast to every entry). All arrays have one value per entry.
    """

    def __init__(self, r, chord, gamma, n_blades, R, r_hub, V, omega, airfoil, tip, hub):
        self.r, self.c, self.g = r, chord, gamma
        with np.errstate(divide="ignore"):
            self.sig = n_blades * chord / (2.0 * np.pi * r)  # local solidity sigma' (r = 0 never solved)
        self.N, self.R, self.rh = n_blades, R, r_hub
        n = np.shape(r)[0]
        self.V = np.broadcast_to(np.asarray(V, dtype=float), (n,))
        self.om = np.broadcast_to(np.asarray(omega, dtype=float), (n,))
        self.af = airfoil
        self.cl_cd = getattr(airfoil, "cl_cd", None)
        self.tip, self.hub = tip, hub
        self.static = np.abs(self.V) < _V_ZERO                # Ning's V = 0 case, per entry
        self.any_static = bool(self.static.any())
        self.all_static = bool(self.static.all())
        self.re = None                                        # set per pass
        self.cc = None                                        # C_compr per entry

    def loads(self, phi, i):
        """Section coefficients at inflow angle phi for entries i."""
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
        """(residual, V_a, V_t) at inflow angle phi for entries i (module notes, eq. (1))."""
        s, c, cn, ct, F = self.loads(phi, i)
        sig = self.sig[i]
        wr = self.om[i] * self.r[i]
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            kp = sig * ct / (4.0 * F * s * c)
            # tangential induction a' = k' / (1 + k') (momentum of the swirl)
            ap = kp / (1.0 + kp)
            bad = np.abs(1.0 + kp) < 1e-6                    # state of Omega r = 0: any nonzero residual
            Vt = ap * wr
            if not self.all_static:
                V = self.V[i]
                k = sig * cn / (4.0 * F * s * s)
                # turbine-frame loading (CCBlade: V -> -V, phi -> -phi, then its phi < 0 flip)
                kt = np.where(phi > 0, -k, k)
                bad_v = np.abs(kt + 1.0) < 1e-6              # state of V = 0: any nonzero residual
                at_mom = kt / (1.0 + kt)
                # Buhl's empirical high-loading correction (turbine-frame k > 2/3)
                g1 = 2.0 * F * kt - (10.0 / 9.0 - F)
                g2 = np.maximum(2.0 * F * kt - (4.0 / 3.0 - F) * F, 0.0)
                g3 = 2.0 * F * kt - (25.0 / 9.0 - 2.0 * F)
                at_emp = np.where(np.abs(g3) < 1e-6, 1.0 - 1.0 / (2.0 * np.sqrt(g2)), (g1 - np.sqrt(g2)) / g3)
                at = np.where(kt <= 2.0 / 3.0, at_mom, at_emp)
                Va = -at * V                                  # u = a_t V_x with V_x = -V
                res = s / (V + Va) - c / (wr - Vt)
            if self.any_static:
                # Ning's V = 0 case: the axial balance fixes phi alone
                res_0 = s * np.abs(s) - sig * cn / (4.0 * F)
                Va_0 = (wr - Vt) * np.tan(phi)
                if self.all_static:
                    res, Va = res_0, Va_0
                else:
                    st = self.static[i]
                    res, Va, bad_v = np.where(st, res_0, res), np.where(st, Va_0, Va), bad_v & ~st
            if not self.all_static:
                bad = bad | bad_v
            res = np.where(bad, 1.0, res)
        return res, Va, Vt

    def residual(self, phi, i):
        return self.induction(phi, i)[0]


def _quadrants(V, gamma):
    """Per-entry bracket order, four (lo, hi) pairs of arrays, searched from lo towards hi (CCBlade's order).

    ``V`` is a scalar or one free stream per entry. The static case has two quadrants; they are
    listed twice so that every entry has four (a second search of a quadrant finds what the first did).
    """
    e, h = _EPS_PHI, 0.5 * np.pi
    prop, neg, hi, lo = (e, h), (-e, -h), (h, np.pi - e), (-h, -np.pi + e)
    orders = (
        (prop, neg, prop, neg),    # static, blade angle >= 0
        (neg, prop, neg, prop),    # static, blade angle < 0
        (prop, neg, hi, lo),       # propeller state, V > 0
        (neg, prop, lo, hi),       # V < 0: windmilling, reversed flow
    )
    V = np.broadcast_to(np.asarray(V, dtype=float), np.shape(gamma))
    static = np.abs(V) < _V_ZERO
    case = np.where(static, np.where(gamma >= 0, 0, 1), np.where(V > 0, 2, 3))
    table = np.array(orders)                                   # (case, quadrant, end)
    return [(table[case, q, 0], table[case, q, 1]) for q in range(4)]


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
    with np.errstate(divide="ignore"):
        moving = 1.0 / np.abs(st.V[idx_rows]) + 1.0 / np.maximum(st.om[idx_rows] * st.r[idx_rows], 1e-3)
    scale = np.where(st.static[idx_rows], 1.0, moving)        # R_0 of the static case is dimensionless
    return conv & np.isfinite(fr) & (np.abs(fr) <= 1e-6 * scale)


def _solve_phi(st: _Stations, idx: np.ndarray, guess: np.ndarray | None = None):
    """Inflow angle at entries idx; returns (phi, ok).

    ``guess`` (previous pass) is tried first on a narrow bracket around it;
    entries whose narrow bracket holds no sign change get the full search.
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
    for lo_all, hi_all in _quadrants(st.V[idx], st.g[idx]):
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
    return solve_bemt_many(rotor, [op], r_m, tip_loss=tip_loss, hub_loss=hub_loss, r_min_fraction=r_min_fraction,
                           r_max_fraction=r_max_fraction, induced=induced, compressibility=compressibility,
                           n_quad=n_quad, strict=strict)[0]


def solve_bemt_many(rotor: Rotor, ops, r_m=None, tip_loss: bool = False, hub_loss: bool = False,
                    r_min_fraction: float = 0.3, r_max_fraction: float = 0.98, induced: bool = True,
                    compressibility: bool = True, n_quad: int = 48, strict: bool = False) -> list:
    """:func:`solve_bemt` at several operating points at once (one result per point, in order).

    The operating points share the air (density, speed of sound, viscosity); each has its own V and
    Omega. Every step runs vectorised over all (point, station) pairs, so a sweep's 61 speeds cost
    about as many numpy calls as one speed. The arithmetic per pair is that of a single solve.
    """
    ops = list(ops)
    if not ops:
        return []
    air = {(o.density_kg_m3, o.speed_of_sound_m_s, o.kinematic_viscosity_m2_s) for o in ops}
    if len(air) > 1:
        raise ValueError(f"solve_bemt_many needs operating points in the same air; got {sorted(air)}")
    V = np.array([float(o.v_m_s) for o in ops])
    om = np.array([float(o.omega_rad_s) for o in ops])
    bad = ~(np.isfinite(V) & np.isfinite(om)) | (om < 0)
    if bad.any():
        j = int(np.argmax(bad))
        raise ValueError(f"operating point needs a finite V and Omega >= 0 rad/s; got V={V[j]}, Omega={om[j]}")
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
    gamma = np.vstack([rotor.twist_at(r_all, v, w) for v, w in zip(V, om)])        # (n_op, n_r)
    op0 = ops[0]
    warnings: list[list[str]] = [[] for _ in ops]
    failed: list[tuple] = [() for _ in ops]
    Va, Vt, ok_all = np.zeros(gamma.shape), np.zeros(gamma.shape), np.ones(gamma.shape, dtype=bool)
    turning = om > 0
    if induced:
        for j in np.flatnonzero(~turning & (V != 0)):
            warnings[j].append("rotor not turning (Omega = 0): no momentum balance, V_a = V_t = 0 (blade element only)")
        rows = np.flatnonzero(turning)
        if len(rows):
            Va[rows], Vt[rows], ok_all[rows], fails = _induced_velocities(
                rotor, r_all, chord, gamma[rows], V[rows], om[rows], op0, (r_lo, r_hi), tip_loss, hub_loss,
                compressibility)
            for j, (bad_r, n_solved) in zip(rows, fails):
                if not bad_r:
                    continue
                failed[j] = bad_r
                msg = (f"BEMT found no root at {len(bad_r)} of {n_solved} stations (r = "
                       + ", ".join(f"{x:.4f}" for x in bad_r[:8]) + (" ..." if len(bad_r) > 8 else "")
                       + f" m) at V = {V[j]:g} m/s, Omega = {om[j]:g} rad/s")
                if strict:
                    raise ModelError(msg)
                warnings[j].append(msg + "; their induced velocities are interpolated from converged neighbours"
                                   if len(bad_r) < n_solved else msg + "; induced velocities set to 0")

    # -- steady section aerodynamics at every station (eq. 3.118, 3.123, 3.124, A.4-A.6) ---------------
    sec = _sections(rotor, r_all[None, :], chord[None, :], gamma, V[:, None], om[:, None], Va, Vt, op0,
                    compressibility)
    _clamp_warnings(rotor.airfoil, r_all, sec, warnings)

    # -- loads: thrust and torque by Gauss quadrature (eq. A.8 f_z, f_x) --------------------------------
    iq = np.searchsorted(r_all, rq)
    q = 0.5 * op0.density_kg_m3 * sec["u0"][:, iq] ** 2 * chord[iq]
    s, c = np.sin(sec["phi"][:, iq]), np.cos(sec["phi"][:, iq])
    fz = q * (sec["cl"][:, iq] * c - sec["cd"][:, iq] * s)
    fx = q * (sec["cl"][:, iq] * s + sec["cd"][:, iq] * c)
    T = N * np.sum(wq * fz, axis=1)
    Q = N * np.sum(wq * rq * fx, axis=1)

    iu = np.searchsorted(r_all, r_user)
    out = []
    for j in range(len(ops)):
        inflow = SteadyInflow(
            r_m=r_user.copy(), u_p_m_s=V[j] + Va[j, iu], u_t_m_s=om[j] * r_user - Vt[j, iu],
            phi_rad=sec["phi"][j, iu], alpha_eff_rad=sec["alpha_eff"][j, iu], lift_slope_1_rad=sec["a_l"][j, iu],
            cl=sec["cl"][j, iu], cd=sec["cd"][j, iu], cm=sec["cm"][j, iu], chord_m=chord[iu],
            reynolds=sec["re"][j, iu], mach=sec["mach"][j, iu], axial_induced_m_s=Va[j, iu],
            tangential_induced_m_s=Vt[j, iu], converged=ok_all[j, iu].copy(), free_stream_m_s=float(V[j]),
            rotor_speed_rad_s=float(om[j]), density_kg_m3=float(op0.density_kg_m3))
        out.append(BemtResult(inflow=inflow, thrust_N=float(T[j]), torque_Nm=float(Q[j]),
                              power_W=float(Q[j]) * float(om[j]), failed_r_m=failed[j],
                              converged=len(failed[j]) == 0, warnings=tuple(warnings[j])))
    return out


def _induced_velocities(rotor, r_all, chord, gamma, V, om, air, r_range, tip_loss, hub_loss, compressibility):
    """V_a, V_t (n_op, n_r), the converged mask and, per point, (failed radii, stations solved).

    Steps 1-3 of the module notes for every (point, station) pair at once; stations without a root
    get the induced velocities of their converged neighbours, those outside [r_min, r_max] the end values.
    """
    n_op, n_r = gamma.shape
    r_lo, r_hi = r_range
    cols = np.flatnonzero((r_all >= r_lo - 1e-12) & (r_all <= r_hi + 1e-12))
    # entry e = (point j, station k) at e = j n_r + k
    r_f, chord_f = np.tile(r_all, n_op), np.tile(chord, n_op)
    V_f, om_f = np.repeat(V, n_r), np.repeat(om, n_r)
    idx = (np.arange(n_op)[:, None] * n_r + cols[None, :]).ravel()
    st = _Stations(r_f, chord_f, gamma.ravel(), rotor.n_blades, rotor.radius_m, rotor.r_root_m, V_f, om_f,
                   rotor.airfoil, tip_loss, hub_loss)
    nu, a_snd = air.kinematic_viscosity_m2_s, air.speed_of_sound_m_s
    # pass 1: Re and Mach without induction (as CCBlade); pass 2: from the solved u_0 (eq. A.4)
    u0 = np.hypot(V_f, om_f * r_f)
    guess = None
    for _ in range(2):
        st.re = u0 * chord_f / nu
        st.cc = compressibility_factor(u0 / a_snd, compressibility)
        phi_s, ok = _solve_phi(st, idx, guess)
        _, va_i, vt_i = st.induction(np.where(ok, phi_s, 0.5), idx)
        Va_f, Vt_f = np.zeros(r_f.shape), np.zeros(r_f.shape)
        Va_f[idx] = np.where(ok, va_i, 0.0)
        Vt_f[idx] = np.where(ok, vt_i, 0.0)
        u0 = u0.copy()
        u0[idx] = np.where(ok, np.hypot(V_f[idx] + Va_f[idx], om_f[idx] * r_f[idx] - Vt_f[idx]), u0[idx])
        guess = np.where(ok, phi_s, np.nan)
    Va, Vt = Va_f.reshape(n_op, n_r), Vt_f.reshape(n_op, n_r)
    ok_all = np.ones(n_op * n_r, dtype=bool)
    ok_all[idx] = ok
    ok_all = ok_all.reshape(n_op, n_r)
    fails = []
    for j in range(n_op):
        okj = ok_all[j, cols]
        fails.append((tuple(float(x) for x in r_all[cols][~okj]), len(cols)))
        if not okj.all():
            good = cols[okj]
            if len(good):
                # interpolate the induced velocities of failed stations from converged neighbours
                Va[j, cols[~okj]] = np.interp(r_all[cols[~okj]], r_all[good], Va[j, good])
                Vt[j, cols[~okj]] = np.interp(r_all[cols[~okj]], r_all[good], Vt[j, good])
    # thesis Section 3.2.2: hold V_a, V_t outside [r_min, r_max] at the end values
    i_lo = int(np.searchsorted(r_all, r_lo - 1e-12))
    i_hi = int(np.searchsorted(r_all, r_hi + 1e-12)) - 1
    for mask, i_end in ((r_all < r_lo - 1e-12, i_lo), (r_all > r_hi + 1e-12, i_hi)):
        Va[:, mask], Vt[:, mask], ok_all[:, mask] = Va[:, [i_end]], Vt[:, [i_end]], ok_all[:, [i_end]]
    return Va, Vt, ok_all, fails


def _sections(rotor, r, chord, gamma, V, om, Va, Vt, op, compressibility) -> dict:
    """Section aerodynamics from the induced velocities; arrays broadcast (points x stations)."""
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
    c3d = finite_blade_correction(rotor.aspect_ratio, mach) if rotor.c3d is None else np.full(mach.shape, rotor.c3d)
    return dict(phi=phi, u0=u0, re=re, mach=mach, alpha=alpha, cl=cl * cc, cd=cd, cm=cm * cc,
                a_l=a0s * c3d * cc, alpha_eff=alpha_eff)


def _clamp_warnings(airfoil, r, sec, warnings) -> None:
    """Append, per operating point (row of ``sec``), a warning where the polar look-up was clamped."""
    for what, fn, val, unit in (("Reynolds number", "re_clamped", sec["re"], None),
                                ("angle of attack", "alpha_clamped", sec["alpha"], "deg")):
        f = getattr(airfoil, fn, None)
        if f is None:
            continue
        clamped = np.asarray(f(val), dtype=bool).reshape(val.shape)
        for j in np.flatnonzero(clamped.any(axis=1)):
            m, v = clamped[j], val[j]
            if unit == "deg":
                lo, hi = (math.degrees(x) for x in airfoil.alpha_range_rad())
                rng = f"{lo:g} to {hi:g} deg"
                got = f"{math.degrees(float(v[m].min())):.1f} to {math.degrees(float(v[m].max())):.1f} deg"
            else:
                lo, hi = airfoil.re_range()
                rng = f"{lo:.3g} to {hi:.3g}"
                got = f"{float(v[m].min()):.3g} to {float(v[m].max()):.3g}"
            warnings[j].append(f"{what} outside the polar's {rng} at {int(m.sum())} of {len(r)} stations "
                               f"(r = {float(r[m].min()):.4f}-{float(r[m].max()):.4f} m, {got}): "
                               "coefficients clamped to the table edge")


def propeller_performance(rotor: Rotor, v_m_s, omega_rad_s: float, density_kg_m3: float = 1.225,
                          speed_of_sound_m_s: float = 340.3, kinematic_viscosity_m2_s: float = 1.46e-5,
                          **bemt_options) -> Performance:
    """Thrust, torque and power against airspeed at one rotor speed (all speeds solved at once).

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
    ops = [OperatingPoint(float(vi), float(omega_rad_s), density_kg_m3, speed_of_sound_m_s, kinematic_viscosity_m2_s)
           for vi in v]
    results = solve_bemt_many(rotor, ops, None, **bemt_options)
    T = np.array([res.thrust_N for res in results])
    Q = np.array([res.torque_Nm for res in results])
    warns = [f"V = {vi:g} m/s: {w}" for vi, res in zip(v, results) for w in res.warnings]
    P = Q * omega_rad_s
    n = omega_rad_s / (2 * np.pi)
    D = 2 * rotor.radius_m
    with np.errstate(divide="ignore", invalid="ignore"):
        ct = T / (density_kg_m3 * n**2 * D**4) if n > 0 else np.full(T.shape, np.nan)
        cp = P / (density_kg_m3 * n**3 * D**5) if n > 0 else np.full(T.shape, np.nan)
    return Performance(v_m_s=v, thrust_N=T, torque_Nm=Q, power_W=P, ct=ct, cp=cp,
                       converged=np.array([res.converged for res in results]),
                       rpm=omega_rad_s * 60 / (2 * np.pi), warnings=tuple(warns))


class InflowFunction:
    """``inflow(v_m_s, omega_rad_s)``: the BEMT inflow at fixed stations for a rig's air and aero options.

    Solved inflows are remembered per operating point (at most ``max_points``), and
    :meth:`prefetch` solves all the speeds of a sweep at once, vectorised across speeds
    (:func:`solve_bemt_many`); the sweep's later calls at those speeds are look-ups.
    The result at a speed is the same whether it was prefetched or solved alone.
    """

    def __init__(self, rotor, stations, air: OperatingPoint, options: dict, max_points: int = 1024):
        self.rotor = rotor
        self.stations = np.asarray(stations, dtype=float)
        self.air = air
        self.options = dict(options)
        self.max_points = int(max_points)
        self._memo: dict = {}

    def _op(self, v: float, omega: float) -> OperatingPoint:
        a = self.air
        return OperatingPoint(v, omega, a.density_kg_m3, a.speed_of_sound_m_s, a.kinematic_viscosity_m2_s)

    def prefetch(self, v_m_s, omega_rad_s: float) -> list:
        """The inflows at the speeds ``v_m_s`` [m/s] and ``omega_rad_s`` [rad/s]; the ones not remembered
        yet are solved at once and remembered."""
        keys = [(float(v), float(omega_rad_s)) for v in np.atleast_1d(v_m_s)]
        found = {k: self._memo.get(k) for k in keys}
        todo = list(dict.fromkeys(k for k, hit in found.items() if hit is None))
        if todo:
            results = solve_bemt_many(self.rotor, [self._op(*k) for k in todo], self.stations, **self.options)
            if len(self._memo) + len(todo) > self.max_points:
                self._memo.clear()
            for k, res in zip(todo, results):
                found[k] = self._memo[k] = res.inflow
        return [found[k] for k in keys]

    def __call__(self, v_m_s: float, omega_rad_s: float) -> SteadyInflow:
        hit = self._memo.get((float(v_m_s), float(omega_rad_s)))
        return hit if hit is not None else self.prefetch([v_m_s], omega_rad_s)[0]


def inflow_function(rig, rotor, stations) -> InflowFunction:
    """``inflow(v_m_s, omega_rad_s)``: the BEMT induced velocities at ``stations`` for the rig's aero options."""
    return InflowFunction(rotor, stations, operating_point_from_rig(rig, 0.0, 0.0), options_from_rig(rig))
