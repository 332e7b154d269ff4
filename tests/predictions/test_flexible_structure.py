"""Flexible-blade structure: the assembled inertial blocks M(t), G(t), N(t) of eq. 3.43-3.63
against a numerical linearisation of the exact kinetic energy of the spinning, tilting rotor
(independent of the printed blocks), and the decisions where the print is inconsistent."""

import numpy as np
import pytest

from exact_kinematics import rodrigues, skew_c

from whirlrig.predictions.blade_structure import LAMBDA_EY, BladeDamping, blade_structure, centre_matrices
from whirlrig.predictions.flexible import flexible_from_parts
from whirlrig.predictions.sections import BladeSections
from whirlrig.predictions.shape_functions import ShapeFunctions, gauss_legendre, tail_integral_matrix


# ---------------------------------------------------------------------------------------------
# exact kinematics (complex-step derivatives; rotations by the exponential map)
# ---------------------------------------------------------------------------------------------


def p_matrix(alpha):
    """P_n = R_{R_bn -> R2} (eq. 3.30), complex-analytic."""
    c, s = np.cos(alpha), np.sin(alpha)
    return np.array([[0, 0, -1], [-c, s, 0], [s, c, 0]], dtype=complex)


def nonuniform_sections(r0=0.03, R=0.4, n=8, j_scale=2e-2):
    r, w = gauss_legendre(r0, R, n)
    x = (r - r0) / (R - r0)
    one = np.ones_like(r)
    m = 0.9 - 0.5 * x + 0.1 * x**2
    j = j_scale * (1 - 0.6 * x)        # large rotary inertia so that its terms are well above the tolerance
    return BladeSections(r, 0.05 * one, 0.01 * one, 0 * one, m, j, 1e7 * one, 50 * one, 300 * one, 20 * one, r0, R)


class ExactRotor:
    """Kinetic energy of N flexible blades on a centre with 6 DOF, from the exact kinematics:
    X = u_c + exp(Lambda_theta) P_n(t) (r e_y + Phi q), section frame exp(Lambda_theta) P_n exp(Lambda_rho),
    rho = (v', theta_t, -h'); T = 1/2 int (rho S |X'|^2 + rho I_y (omega . y_bar)^2) dr."""

    def __init__(self, sec, shapes, n_blades, omega, azimuth):
        self.sec, self.sh, self.N, self.om, self.az = sec, shapes, n_blades, omega, azimuth
        self.Phi, dPhi, self.Phit = shapes.displacement_matrices(sec.r_m)
        self.S = np.einsum("ab,nbq->naq", LAMBDA_EY, dPhi)
        self.nb = shapes.n_per_blade
        self.nd = n_blades * self.nb + 6
        _, self.w = gauss_legendre(sec.r_root_m, sec.r_tip_m, sec.r_m.size)

    def config(self, y, t):
        N, nb, nq = self.N, self.nb, self.sh.n_q
        uc, th = y[N * nb:N * nb + 3], y[N * nb + 3:]
        R = rodrigues(th[None, :])[0]
        X, Q = [], []
        for k in range(N):
            qk, tk = y[k * nb:k * nb + nq], y[k * nb + nq:(k + 1) * nb]
            P = p_matrix(self.az + 2 * np.pi * k / N + self.om * t)
            s = np.einsum("naq,q->na", self.Phi.astype(complex), qk)
            s[:, 1] += self.sec.r_m
            rho = np.einsum("naq,q->na", self.S.astype(complex), qk)
            rho[:, 1] += self.Phit @ tk
            X.append(uc[None, :] + np.einsum("ab,bc,nc->na", R, P, s))
            Q.append(np.einsum("ab,bc,ncd->nad", R, P, rodrigues(rho)))
        return np.array(X), np.array(Q)

    def _rates(self, y, t, h=1e-20):
        yc = y.astype(complex)
        _, Q0 = self.config(yc, t)
        Q0 = Q0.real
        V, A = [], []
        for j in range(self.nd):
            e = yc.copy()
            e[j] += 1j * h
            X, Q = self.config(e, t)
            V.append(X.imag / h)
            A.append(np.einsum("Nnk,Nnk->Nn", Q0[..., :, 0], (Q.imag / h)[..., :, 2]))   # d omega_ybar / d y'_j
        X, Q = self.config(yc, t + 1j * h)
        om_t = np.einsum("Nnk,Nnk->Nn", Q0[..., :, 0], (Q.imag / h)[..., :, 2])
        return np.array(V), X.imag / h, np.array(A), om_t

    def mass_and_momentum(self, y, t):
        V, Xt, A, om_t = self._rates(y, t)
        m, j, w = self.sec.mass_per_length_kg_m, self.sec.polar_inertia_per_length_kg_m, self.w
        M = np.einsum("n,aNnk,bNnk->ab", w * m, V, V) + np.einsum("n,aNn,bNn->ab", w * j, A, A)
        b = np.einsum("n,aNnk,Nnk->a", w * m, V, Xt) + np.einsum("n,aNn,Nn->a", w * j, A, om_t)
        return M, b

    def c(self, y, t, h=1e-20):
        X, Q = self.config(y.astype(complex), t + 1j * h)
        _, Q0 = self.config(y.astype(complex), t)
        om_t = np.einsum("Nnk,Nnk->Nn", Q0.real[..., :, 0], (Q.imag / h)[..., :, 2])
        Xt = X.imag / h
        m, j, w = self.sec.mass_per_length_kg_m, self.sec.polar_inertia_per_length_kg_m, self.w
        return 0.5 * np.einsum("n,Nnk,Nnk->", w * m, Xt, Xt) + 0.5 * np.einsum("n,Nn,Nn->", w * j, om_t, om_t)

    def linearised(self, t=0.0, h=1e-5):
        """(M, G, N) of d/dt dT/dy' - dT/dy = M y'' + G y' + N y + const (Lagrange, linearised at y = 0)."""
        nd = self.nd
        z = np.zeros(nd)
        dt = 1e-4 / self.om
        M0, _ = self.mass_and_momentum(z, t)
        Mdot = (self.mass_and_momentum(z, t + dt)[0] - self.mass_and_momentum(z, t - dt)[0]) / (2 * dt)

        def D_at(tt):
            D = np.zeros((nd, nd))
            for k in range(nd):
                e = np.zeros(nd)
                e[k] = h
                D[:, k] = (self.mass_and_momentum(e, tt)[1] - self.mass_and_momentum(-e, tt)[1]) / (2 * h)
            return D

        D = D_at(t)
        Ddot = (D_at(t + dt) - D_at(t - dt)) / (2 * dt)
        H = np.zeros((nd, nd))
        for a in range(nd):
            for b in range(a, nd):
                ea, eb = np.zeros(nd), np.zeros(nd)
                ea[a], eb[b] = h, h
                H[a, b] = H[b, a] = (self.c(ea + eb, t) - self.c(ea - eb, t) - self.c(eb - ea, t)
                                     + self.c(-ea - eb, t)) / (4 * h * h)
        return M0, Mdot + D - D.T, Ddot - H


def model_for(sec, shapes, n_blades):
    w = gauss_legendre(sec.r_root_m, sec.r_tip_m, sec.r_m.size)[1]
    m, j, r = sec.mass_per_length_kg_m, sec.polar_inertia_per_length_kg_m, sec.r_m
    # centre inertia from the same blades (eq. 3.47, 3.50-3.51), no hub
    return flexible_from_parts(sec, shapes, BladeDamping(), n_blades=n_blades, length_m=0.5,
                               propeller_mass_kg=n_blades * (w @ m), J1_kg_m2=n_blades * (w @ (m * r * r)),
                               J2_kg_m2=n_blades / 2 * (w @ (m * r * r) + w @ j), pylon_inertia_kg_m2=1.0,
                               pylon_polar_inertia_kg_m2=0.0, stiffness_Nm_rad=(1.0, 1.0), damping_N_m_s_rad=(0.0, 0.0))


# the 4-blade case runs the same blade-by-blade code at 2-3x the cost of the 3-blade one (the exact reference
# linearises every blade's kinetic energy): it is in the slow run (-m slow); the even blade count's own path,
# the differential coordinate of the multi-blade transform, is tests/predictions/test_mbc.py's (3-7 blades)
@pytest.mark.parametrize("n_blades, azimuth, omega", [(3, 0.4, 30.0), pytest.param(4, 1.3, 55.0, marks=pytest.mark.slow)])
def test_inertial_blocks_match_linearised_exact_kinetic_energy(n_blades, azimuth, omega):
    sec = nonuniform_sections()
    sh = ShapeFunctions(1, 1, 1, 1, sec.r_root_m, sec.r_tip_m)
    Mr, Gr, Nr = ExactRotor(sec, sh, n_blades, omega, azimuth).linearised()
    M, G, Nm, _, _ = model_for(sec, sh, n_blades).centre_structural_yc(omega, azimuth)
    np.testing.assert_allclose(M, Mr, atol=1e-12 * np.abs(Mr).max())
    np.testing.assert_allclose(G, Gr, atol=1e-7 * np.abs(Gr).max())
    np.testing.assert_allclose(Nm, Nr, atol=2e-6 * np.abs(Nr).max())
    # the reference is not vacuous: the rotary-inertia terms are far above the tolerance
    j_terms = model_for(sec, sh, n_blades).blade.YN_per_omega2[3:, :] * omega**2
    assert np.abs(j_terms).max() > 1e3 * 2e-6 * np.abs(Nr).max()


def test_symmetric_part_of_velocity_terms_is_the_mass_derivative():
    # G(t) of eq. 3.55 is the total velocity coefficient: skew Lagrangian part + dM/dt (symmetric)
    sec = nonuniform_sections(n=12)
    sh = ShapeFunctions(2, 1, 2, 2, sec.r_root_m, sec.r_tip_m)
    om, az, h = 40.0, 0.7, 1e-6
    mod = model_for(sec, sh, 3)
    M, G, _, _, _ = mod.centre_structural_yc(om, az)
    dM = (mod.centre_structural_yc(om, az + h)[0] - mod.centre_structural_yc(om, az - h)[0]) / (2 * h) * om
    np.testing.assert_allclose(0.5 * (G + G.T), dM, atol=1e-7 * np.abs(G).max())


def test_centre_gyroscopic_block_is_skew_with_the_sign_of_dH_dt():
    # decision 2: printed G^d (3.59) is symmetric; H = -J1 Omega x2 gives pitch row -J1 Omega psi'
    Md, Gd = centre_matrices(0.12, 880e-6, 446e-6)
    np.testing.assert_array_equal(Gd, -Gd.T)
    assert Gd[4, 5] == -880e-6 and Gd[5, 4] == 880e-6
    assert np.allclose(np.diag(Md), [0.12, 0.12, 0.12, 880e-6, 446e-6, 446e-6])


def test_torsional_inertia_spin_softening_term_of_centre_rows_is_not_zero():
    # the printed term int P Lambda_ez J Lambda_ey d_r Phi of 3.63 vanishes identically;
    # the derivation (pinned against the exact energy above) gives -rho I_y e_x v'
    sec = nonuniform_sections()
    sh = ShapeFunctions(0, 0, 2, 0, sec.r_root_m, sec.r_tip_m)
    bs = blade_structure(sec, sh)
    r, w = gauss_legendre(sec.r_root_m, sec.r_tip_m, sec.r_m.size)
    dv = sh.field("v", r).d1
    m, j = sec.mass_per_length_kg_m, sec.polar_inertia_per_length_kg_m
    expected = np.zeros((3, 2))
    expected[0] = (w * m * r) @ sh.field("v", r).phi - (w * j) @ dv     # e_x e_z^T Phi (3.63) and the J term
    np.testing.assert_allclose(bs.YN_per_omega2[3:, :], expected, rtol=1e-12, atol=1e-15)


def test_monomial_and_jacobi_bases_give_the_same_frequencies():
    sec = nonuniform_sections(n=24)
    om = 80.0
    freqs = []
    for basis in ("monomial", "jacobi"):
        sh = ShapeFunctions(4, 2, 4, 3, sec.r_root_m, sec.r_tip_m, basis=basis)
        bs = blade_structure(sec, sh)
        K = bs.K + om**2 * (bs.Kp_per_omega2 + bs.N_per_omega2)
        A = np.block([[np.zeros_like(K), np.eye(len(K))], [-np.linalg.solve(bs.M, K), -np.linalg.solve(bs.M, om * bs.G_per_omega)]])
        lam = np.linalg.eigvals(A)
        freqs.append(np.sort(np.abs(lam.imag)))
    np.testing.assert_allclose(freqs[0], freqs[1], rtol=1e-8)
    # and the jacobi basis is orthogonal: a uniform-mass blade has a diagonal mass block per field
    r, w = gauss_legendre(0.0, 1.0, 30)
    sh = ShapeFunctions(6, 4, 6, 5, 0.0, 1.0)
    G = np.einsum("n,na,nb->ab", w, sh.field("h", r).phi, sh.field("h", r).phi)
    np.testing.assert_allclose(G - np.diag(np.diag(G)), 0.0, atol=1e-14)


def test_shape_functions_satisfy_the_clamp_conditions():
    sh = ShapeFunctions(6, 4, 6, 5, 0.019, 0.2)
    for f in "hv":          # eq. 3.7-3.8: deflection and slope vanish at the root
        fv = sh.field(f, [0.019])
        assert np.all(fv.phi == 0) and np.all(fv.d1 == 0)
    for f in "wt":          # displacement and torsion vanish
        assert np.all(sh.field(f, [0.019]).phi == 0)
    for f in "hwvt":
        np.testing.assert_allclose(sh.field(f, [0.2]).phi, 1.0)


def test_tail_integral_is_exact_for_polynomials_and_gives_the_centrifugal_tension():
    S = tail_integral_matrix(20)
    s, _ = np.polynomial.legendre.leggauss(20)
    np.testing.assert_allclose(S @ s**7, (1 - s**8) / 8, atol=1e-14)
    # uniform blade: N(r) / Omega^2 = m (R^2 - r^2) / 2 -> prestress of the v field
    r0, R, m = 0.1, 1.0, 2.0
    r, w = gauss_legendre(r0, R, 20)
    one = np.ones_like(r)
    sec = BladeSections(r, one, one, one, m * one, 1e-3 * one, one, one, one, one, r0, R)
    sh = ShapeFunctions(0, 0, 3, 0, r0, R)
    dv = sh.field("v", r).d1
    expected = np.einsum("n,na,nb->ab", w * m * (R**2 - r**2) / 2, dv, dv)
    np.testing.assert_allclose(blade_structure(sec, sh).Kp_per_omega2, expected, rtol=1e-12)


def test_sections_off_the_gauss_stations_are_refused():
    from whirlrig.base.errors import ModelError

    r = np.linspace(0.1, 1.0, 10)
    one = np.ones_like(r)
    sec = BladeSections(r, one, one, one, one, one, one, one, one, one, 0.1, 1.0)
    with pytest.raises(ModelError, match="Gauss-Legendre"):
        blade_structure(sec, ShapeFunctions(1, 1, 1, 1, 0.1, 1.0))
