"""Flexible-blade aerodynamics (Appendix A): the assembled Jacobians of the generalised aerodynamic
forces against finite differences of an exact (nonlinear) strip-theory model of the deformed,
rotating, tilting blades; the rigid limit; the follower-thrust cancellation."""

import numpy as np
import pytest

from exact_kinematics import rodrigues, skew_c

from whirlrig.predictions.blade_structure import LAMBDA_EY, BladeDamping
from whirlrig.predictions.flexible import flexible_from_parts
from whirlrig.predictions.model import build_model, rpm_to_rad_s
from whirlrig.predictions.sections import BladeSections, SteadyInflow
from whirlrig.predictions.shape_functions import ShapeFunctions, gauss_legendre
from whirlrig.base.config import load_rig

RHO = 1.225
ZERO_SHAPES = ["model.shape_functions.in_plane_h=0", "model.shape_functions.traction_w=0",
               "model.shape_functions.out_of_plane_v=0", "model.shape_functions.torsion_t=0"]




def sections(r0=0.02, R=0.2, n=10):
    r, _ = gauss_legendre(r0, R, n)
    one = np.ones_like(r)
    chord = 0.025 + 0.02 * np.sin(np.pi * (r - r0) / (R - r0))
    return BladeSections(r, chord, 0.003 * one, 0 * one, 0.05 * one, 1e-6 * one, 1e6 * one, 1.0 * one, 30 * one,
                         1.0 * one, r0, R)


def inflow_for(sec, V, om, a_l=5.0, cd=0.02, cm=-0.08, alpha0=-0.07):
    """A steady inflow with arbitrary smooth induced velocities (frozen, as the model assumes)."""
    r = sec.r_m
    va, vt = 0.6 + 0.1 * V * r / r[-1], 0.4 * r / r[-1]
    up, ut = V + va, om * r - vt
    phi = np.arctan2(up, ut)
    gamma = np.arctan(0.33 / (2 * np.pi * r)) + 0.05
    z = np.zeros_like(r)
    inf = SteadyInflow(r, up, ut, phi, gamma - phi - alpha0, a_l + z, z, cd + z, cm + z, sec.chord_m, z, z, va, vt,
                       np.ones_like(r, bool), V, om, RHO)
    return inf, dict(va=va, vt=vt, gamma=gamma, a_l=a_l, cd=cd, cm=cm, alpha0=alpha0)


class ExactAero:
    """Generalised aerodynamic forces of N deformed blades from exact kinematics and the nonlinear
    section law f(u) = 1/2 rho c u0 [Cl (u_P, 0, u_T) + Cd (u_T, 0, -u_P)], Cl = a_l (gamma - atan(u_P/u_T) - alpha_0),
    u = (section frame)^T (X' - v_inf) + V_t e_x + V_a e_z (eq. 3.74-3.77: the induced velocities belong to the
    deformed section). Blade rows by virtual power (force on Phi q', moment m_0 y_bar on the elastic rotation
    S q' + e_y Phi_t t'); centre rows: total force and total moment about the centre in R1 (the rigid model's
    generalised forces, so the follower terms of A.13 are included)."""

    def __init__(self, sec, shapes, N, om, az, V, p):
        self.sec, self.sh, self.N, self.om, self.az, self.V, self.p = sec, shapes, N, om, az, V, p
        self.Phi, dPhi, self.Phit = shapes.displacement_matrices(sec.r_m)
        self.S = np.einsum("ab,nbq->naq", LAMBDA_EY, dPhi)
        self.nb = shapes.n_per_blade
        self.nd = N * self.nb + 6
        _, self.w = gauss_legendre(sec.r_root_m, sec.r_tip_m, sec.r_m.size)

    def _P(self, k, t=0.0):
        a = self.az + 2 * np.pi * k / self.N + self.om * t
        c, s = np.cos(a), np.sin(a)
        return np.array([[0, 0, -1], [-c, s, 0], [s, c, 0]], dtype=complex)

    def config(self, y, t):
        N, nb, nq = self.N, self.nb, self.sh.n_q
        uc, th = y[N * nb:N * nb + 3], y[N * nb + 3:]
        R = rodrigues(th[None, :])[0]
        X, Q = [], []
        for k in range(N):
            qk, tk = y[k * nb:k * nb + nq], y[k * nb + nq:(k + 1) * nb]
            P = self._P(k, t)
            s = np.einsum("naq,q->na", self.Phi.astype(complex), qk)
            s[:, 1] += self.sec.r_m
            rho = np.einsum("naq,q->na", self.S.astype(complex), qk)
            rho[:, 1] += self.Phit @ tk
            X.append(uc[None, :] + np.einsum("ab,bc,nc->na", R, P, s))
            Q.append(np.einsum("ab,bc,ncd->nad", R, P, rodrigues(rho)))
        return np.array(X), np.array(Q)

    def velocity(self, y, yd, h=1e-20):
        yc = y.astype(complex)
        V = np.zeros((self.nd,) + self.config(yc, 0.0)[0].shape)
        for j in range(self.nd):
            e = yc.copy()
            e[j] += 1j * h
            V[j] = self.config(e, 0.0)[0].imag / h
        Xt = self.config(yc, 1j * h)[0].imag / h
        return np.einsum("aNnk,a->Nnk", V, yd) + Xt

    def forces(self, y, yd):
        N, nb, nq = self.N, self.nb, self.sh.n_q
        X, Q = self.config(y.astype(complex), 0.0)
        X, Q = X.real, Q.real
        Xd = self.velocity(y, yd)
        p, r, c = self.p, self.sec.r_m, self.sec.chord_m
        ub = np.einsum("Nnkj,Nnk->Nnj", Q, Xd - np.array([self.V, 0, 0]))
        ub[..., 0] += p["vt"]
        ub[..., 2] += p["va"]
        uP, uT = ub[..., 2], -ub[..., 0]
        u0 = np.hypot(uP, uT)
        cl = p["a_l"] * (p["gamma"] - np.arctan2(uP, uT) - p["alpha0"])
        q = 0.5 * RHO * c * u0
        Fs = np.stack([q * (cl * uP + p["cd"] * uT), 0 * uP, q * (cl * uT - p["cd"] * uP)], -1)
        m0 = 0.5 * RHO * (np.hypot(self.V + p["va"], self.om * r - p["vt"])) ** 2 * c**2 * p["cm"]   # A.8, fixed magnitude
        F1 = np.einsum("Nnij,Nnj->Nni", Q, Fs)
        M1 = m0[None, :, None] * Q[..., :, 1]
        R = rodrigues(y[None, N * nb + 3:].astype(complex))[0].real
        uc = y[N * nb:N * nb + 3]
        out = np.zeros(self.nd)
        for k in range(N):
            B = R @ self._P(k).real
            Fb, Mb = F1[k] @ B, M1[k] @ B
            out[k * nb:k * nb + nq] = (np.einsum("n,nkq,nk->q", self.w, self.Phi, Fb)
                                       + np.einsum("n,nkq,nk->q", self.w, self.S, Mb))
            out[k * nb + nq:(k + 1) * nb] = np.einsum("n,nq,n->q", self.w, self.Phit, Mb[:, 1])
            out[N * nb:N * nb + 3] += self.w @ F1[k]
            out[N * nb + 3:] += self.w @ (np.cross(X[k] - uc[None, :], F1[k]) + M1[k])
        return out

    def jacobians(self, h=1e-6):
        z = np.zeros(self.nd)
        As, Ad = np.zeros((self.nd, self.nd)), np.zeros((self.nd, self.nd))
        for j in range(self.nd):
            e = np.zeros(self.nd)
            e[j] = h
            As[:, j] = (self.forces(e, z) - self.forces(-e, z)) / (2 * h)
            Ad[:, j] = (self.forces(z, e) - self.forces(z, -e)) / (2 * h)
        return Ad, As


def _model(sec, sh, N):
    return flexible_from_parts(sec, sh, BladeDamping(), n_blades=N, length_m=0.135, propeller_mass_kg=0.12,
                               J1_kg_m2=880e-6, J2_kg_m2=446e-6, pylon_inertia_kg_m2=0.0146,
                               pylon_polar_inertia_kg_m2=1e-7, stiffness_Nm_rad=(6.0, 6.0), damping_N_m_s_rad=(0.01, 0.01))


# the 4-blade case runs the same blade-by-blade code at 3x the cost of the 3-blade one (the exact strip-theory
# reference differentiates every blade's loads): it is in the slow run (-m slow); the even blade count's own path,
# the differential coordinate of the multi-blade transform, is tests/predictions/test_mbc.py's (3-7 blades)
@pytest.mark.parametrize("N, az, V", [(3, 0.4, 9.0), pytest.param(4, 1.1, 3.0, marks=pytest.mark.slow)])
def test_aero_jacobians_match_exact_strip_theory(N, az, V):
    sec = sections()
    sh = ShapeFunctions(2, 1, 2, 2, sec.r_root_m, sec.r_tip_m)
    om = 209.4
    inf, p = inflow_for(sec, V, om)
    Ad_ref, As_ref = ExactAero(sec, sh, N, om, az, V, p).jacobians()
    Ad, As, F, _ = _model(sec, sh, N).aero_yc(V, om, inf, az)
    np.testing.assert_allclose(Ad, Ad_ref, atol=1e-7 * np.abs(Ad_ref).max())
    np.testing.assert_allclose(As, As_ref, atol=1e-7 * np.abs(As_ref).max())
    # non-vacuous: blade torsion, steady-load rotation and the section moment all contribute
    nq = sh.n_q
    assert np.abs(As[:nq, nq:sh.n_per_blade]).max() > 1e-3 * np.abs(As).max()      # Z_t (A.10)
    assert -F[0] > 0.5                                                               # thrust upstream


def test_printed_Z_matrices_are_reproduced():
    """A.3, A.9, A.10 as printed (with A.9's missing trailing Phi) from the section derivative Z_nu."""
    from whirlrig.predictions.blade_aero import blade_aero
    from whirlrig.predictions.blade_structure import blade_structure
    from whirlrig.predictions.rigid import section_derivatives

    sec = sections()
    sh = ShapeFunctions(2, 0, 2, 2, sec.r_root_m, sec.r_tip_m)
    om, V = 209.4, 8.0
    inf, _ = inflow_for(sec, V, om, cd=0.03, cm=0.0)
    bs = blade_structure(sec, sh)
    ba = blade_aero(inf, bs, V, om)
    q = 0.5 * RHO * inf.lift_slope_1_rad * inf.chord_m
    qd = 0.5 * RHO * inf.cd * inf.chord_m
    uP, uT, u0, a = inf.u_p_m_s, inf.u_t_m_s, inf.u0_m_s, inf.alpha_eff_rad
    l1, l2, l3 = a * uP / u0 - uT / u0, a * uT / u0 + uP / u0, a * u0
    d1, d2, d3 = uT**2 / u0 + u0, uP**2 / u0 + u0, uT * uP / u0
    r = inf.r_m
    Zt = np.zeros((r.size, 3))                                              # A.10 (per unit Phi_t)
    Zt[:, 0] = q * (V * uP * l2 - r * om * (uP * l1 + l3)) + qd * (V * d1 - r * om * d3)
    Zt[:, 2] = q * (V * (uT * l2 + l3) - r * om * uT * l1) + qd * (-V * d3 + r * om * d2)
    Z, f = section_derivatives(inf)
    phit = bs.Phi_t
    # force row of A.7, torsion column: int (Z_t - Lambda_f e_y Phi_t)
    lf_ey = np.cross(f, np.array([0.0, 1.0, 0.0]))                         # Lambda_f e_y = f x e_y
    expected = np.einsum("n,nk,nq->kq", bs.w_m, Zt - lf_ey, phit)
    np.testing.assert_allclose(ba.K_cb[:3, sh.n_q:], expected, rtol=1e-10, atol=1e-12)
    # blade row, q' column (A.2, A.3): int Phi^T Z_nu Phi
    np.testing.assert_allclose(ba.C_bb[:sh.n_q, :sh.n_q], np.einsum("n,nka,nkl,nlb->ab", bs.w_m, bs.Phi, Z, bs.Phi),
                               rtol=1e-12)


def synthetic_inflow(r, V=150.0, om=157.0):
    up, ut = V + 0 * r, om * r
    z = 0 * r
    return SteadyInflow(r, up, ut, np.arctan2(up, ut), 0.05 + z, 6.28 + z, 0.3 + z, 0.01 + z, -0.05 + z, 0.15 + z,
                        z, z, z, z, np.ones_like(r, bool), V, om, RHO)


@pytest.mark.parametrize("config", ["gaudemaris_test_case", "flexible_pylon"])
def test_zero_shape_functions_give_the_rigid_blade_model(config):
    rig = load_rig(config, ZERO_SHAPES)
    flex = build_model(rig, flexible=True).core
    rigid = build_model(rig, flexible=False).core
    assert flex.n_dof == 2 and flex.name == "flexible-blade"
    om = rpm_to_rad_s(rig.operating.rotor_speed_rpm)
    for a, b in zip(flex.structural(om), rigid.structural(om)):
        np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-15)
    v = rig.operating.free_stream_max_m_s
    for inf in (synthetic_inflow(flex.blade.r_m, v, om), flex.inflow_fn(v, om)):
        for a, b in zip(flex.aero(v, om, inf), rigid.aero(v, om, inf)):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-14 * np.abs(b).max())


def test_follower_thrust_through_the_pivot_makes_no_moment():
    """Decision 4: T3's rotation of the steady force and K_a^stat (f_cx = -T) cancel exactly for the
    rigid-pylon kinematics, so the flag that removes both changes nothing, while thrust is large."""
    rig = load_rig("flexible_pylon")
    on = build_model(rig, flexible=True).core
    off = build_model(load_rig("flexible_pylon", ["aero.thrust_stiffness=false"]), flexible=True).core
    om = rpm_to_rad_s(2000)
    inf = on.inflow_fn(7.0, om)
    Ca1, Ka1, F = on.aero(7.0, om, inf)
    Ca2, Ka2, _ = off.aero(7.0, om, inf)
    assert -F[0] > 2.0                      # about 3 N of thrust at 7 m/s
    np.testing.assert_allclose(Ka1, Ka2, atol=1e-12 * np.abs(Ka1).max())
    np.testing.assert_array_equal(Ca1, Ca2)
    # each term alone is of the size L T
    Ca, Ka, F = on.aero_y(7.0, om, inf)
    assert abs(on.length_m * F[0]) > 0.3
