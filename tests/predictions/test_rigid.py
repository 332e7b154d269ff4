"""Rigid-blade whirl model: closed forms, energy, and the aerodynamic derivatives against
finite differences of the exact nonlinear hub loads (the independent check of Appendix A's
centre blocks, of T3 and of K_a^stat)."""

import numpy as np
import pytest
import scipy.linalg as sla

from whirlrig.predictions.eigen import SecondOrder, eigen, state_matrix
from whirlrig.predictions.rigid import RigidBladeModel, blade_rotation, hub_aero_matrices, section_derivatives
from whirlrig.predictions.sections import SteadyInflow

R0, RT = 0.01905, 0.2
PITCH = 0.33
ALPHA0 = np.radians(-4.0)
A_L = 2 * np.pi * 0.77
CD = 0.02
RHO = 1.225
OMEGA = 2000 * 2 * np.pi / 60


def stations(n=24):
    x, w = np.polynomial.legendre.leggauss(n)
    return R0 + (x + 1) / 2 * (RT - R0), w * (RT - R0) / 2


def chord(r):
    return 0.025 + 0.02 * np.sin(np.pi * (r - R0) / (RT - R0))


def twist(r):
    return np.arctan(PITCH / (2 * np.pi * r))


def induced(r, v):
    # arbitrary smooth induced velocities, fixed in the blade frame (the model's assumption)
    return 0.8 + 0.05 * v * (r / RT), 0.3 * (r / RT)


def inflow(v, om, r):
    va, vt = induced(r, v)
    up, ut = v + va, om * r - vt
    phi = np.arctan2(up, ut)
    z = np.zeros_like(r)
    return SteadyInflow(r, up, ut, phi, twist(r) - phi - ALPHA0, A_L + z, z, CD + z, z, chord(r), z, z,
                        va + z, vt + z, np.ones_like(r, bool), v, om, RHO)


def make_model(v=9.0, **kw):
    r, w = stations()
    args = dict(length_m=0.135, pylon_inertia_kg_m2=33.68e-6, pylon_polar_inertia_kg_m2=0.1135e-6,
                motor_mass_kg=0.8, propeller_mass_kg=0.12, J1_kg_m2=880.01e-6, J2_kg_m2=446.32e-6,
                stiffness_Nm_rad=(6.01, 6.01), damping_N_m_s_rad=(0.01, 0.01), n_blades=3,
                stations_m=r, weights_m=w, inflow_fn=lambda V, om: inflow(V, om, r))
    args.update(kw)
    return RigidBladeModel(**args)


def section_force(u_blade, r):
    """Exact (nonlinear) section force per length in blade axes, for blade-relative velocity u_blade."""
    uP, uT = u_blade[..., 2], -u_blade[..., 0]
    u0 = np.hypot(uP, uT)
    cl = A_L * (twist(r) - np.arctan2(uP, uT) - ALPHA0)
    q = 0.5 * RHO * chord(r) * u0
    return np.stack([q * (cl * uP + CD * uT), np.zeros_like(uP), q * (cl * uT - CD * uP)], -1)


def skew(x):
    return np.array([[0, -x[2], x[1]], [x[2], 0, -x[0]], [-x[1], x[0], 0]])


def pivot_moment(y, yd, v, L=0.135, n_blades=3, azimuth=0.3):
    """Exact aerodynamic moment about the pivot (y1 and z1 components) for pylon angles y and rates yd."""
    r, w = stations()
    th_c = np.array([0.0, y[0], y[1]])
    om_c = np.array([0.0, yd[0], yd[1]])
    R = sla.expm(skew(th_c))
    rc = R @ np.array([-L, 0.0, 0.0])
    vc = np.cross(om_c, rc)
    va, vt = induced(r, v)
    Mp = np.zeros(3)
    for n in range(n_blades):
        P = blade_rotation(azimuth + 2 * np.pi * n / n_blades)
        RP = R @ P
        pos = rc[None, :] + (RP @ np.array([0.0, 1.0, 0.0]))[None, :] * r[:, None]
        vel = vc[None, :] + np.cross(om_c[None, :], pos - rc[None, :]) + (RP @ np.array([-1.0, 0, 0]))[None, :] * (OMEGA * r[:, None])
        rel = vel - np.array([v, 0.0, 0.0])[None, :]
        u_b = rel @ RP + np.stack([vt + 0 * r, 0 * r, va + 0 * r], -1)    # (RP)^T rel, plus induced
        f = section_force(u_b, r) @ RP.T                                  # to R1
        Mp += np.einsum("i,ij->j", w, np.cross(pos, f))
    return Mp[1:]


def test_section_derivative_matches_finite_difference():
    r, _ = stations(8)
    v = 8.0
    inf = inflow(v, OMEGA, r)
    Z, f0 = section_derivatives(inf)
    u_ss = np.stack([-inf.u_t_m_s, 0 * r, inf.u_p_m_s], -1)
    np.testing.assert_allclose(section_force(u_ss, r), f0, rtol=1e-12, atol=1e-12)
    h = 1e-6
    for j in (0, 2):
        du = np.zeros(3)
        du[j] = h
        fd = (section_force(u_ss + du, r) - section_force(u_ss - du, r)) / (2 * h)
        np.testing.assert_allclose(Z[:, :, j], fd, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("v", [0.0, 7.0, 12.0])
def test_aero_matrices_match_exact_hub_loads(v):
    m = make_model()
    Ca, Ka, F = m.aero(v, OMEGA)
    h = 1e-6
    Ka_fd = np.zeros((2, 2))
    Ca_fd = np.zeros((2, 2))
    for j in range(2):
        e = np.zeros(2)
        e[j] = h
        Ka_fd[:, j] = -(pivot_moment(e, 0 * e, v) - pivot_moment(-e, 0 * e, v)) / (2 * h)
        Ca_fd[:, j] = -(pivot_moment(0 * e, e, v) - pivot_moment(0 * e, -e, v)) / (2 * h)
    scale = np.abs(Ka).max()
    np.testing.assert_allclose(Ka, Ka_fd, atol=1e-6 * scale + 1e-9)
    np.testing.assert_allclose(Ca, Ca_fd, atol=1e-6 * np.abs(Ca).max() + 1e-9)
    # thrust really is there at low speed (so that the follower-thrust cancellation, T3 + K_a^stat,
    # tested above is not vacuous)
    if v <= 7.0:
        assert -F[0] > 0.5


@pytest.mark.parametrize("n_blades", [3, 4, 5])
def test_hub_matrices_do_not_depend_on_azimuth(n_blades):
    r, w = stations()
    inf = inflow(9.0, OMEGA, r)
    Cf, Kf, _ = hub_aero_matrices(inf, w, n_blades, 9.0)
    # the same loads summed with blades shifted by an arbitrary azimuth
    import whirlrig.predictions.rigid as rigid

    orig = rigid.blade_rotation
    try:
        rigid.blade_rotation = lambda a: orig(np.asarray(a) + 0.7)
        Cf2, Kf2, _ = hub_aero_matrices(inf, w, n_blades, 9.0)
    finally:
        rigid.blade_rotation = orig
    np.testing.assert_allclose(Cf2, Cf, rtol=1e-9, atol=1e-12 * np.abs(Cf).max())
    np.testing.assert_allclose(Kf2, Kf, rtol=1e-9, atol=1e-12 * np.abs(Kf).max())


def test_exact_pivot_moment_is_azimuth_independent_for_three_blades():
    # to first order in y the hub loads of N >= 3 blades do not depend on the azimuth (MBC premise)
    y = np.array([1e-6, -2e-6])
    np.testing.assert_allclose(pivot_moment(y, 0 * y, 9.0, azimuth=0.0), pivot_moment(y, 0 * y, 9.0, azimuth=1.1),
                               rtol=1e-5)


def closed_form(model, omega):
    I = model.pitch_inertia_kg_m2()
    J = model.J1_kg_m2 + model.pylon_polar_inertia_kg_m2
    K = model.stiffness_Nm_rad[0]
    # I w^2 -+ J1 Omega w - K = 0
    wb = (-J * omega + np.sqrt((J * omega) ** 2 + 4 * I * K)) / (2 * I)
    wf = (J * omega + np.sqrt((J * omega) ** 2 + 4 * I * K)) / (2 * I)
    return wb, wf


@pytest.mark.parametrize("rpm", [0.0, 1000.0, 2000.0, 6000.0])
def test_conservative_system_matches_closed_form(rpm):
    m = make_model(damping_N_m_s_rad=(0.0, 0.0))
    om = rpm * 2 * np.pi / 60
    M, C, K = m.structural(om)
    sol = eigen(state_matrix(SecondOrder(M, C, K, 0 * M, 0 * M)))
    lam = sol.eigenvalues
    assert np.all(np.abs(lam.real) < 1e-9 * np.abs(lam))
    w = np.sort(lam.imag[lam.imag > 0])
    wb, wf = closed_form(m, om)
    np.testing.assert_allclose(w, np.sort([wb, wf]), rtol=1e-6)
    # the gyroscopic matrix is skew (the printed 3.59 is symmetric)
    np.testing.assert_allclose(C, -C.T, atol=0)


def test_gyroscopic_energy_is_conserved_in_time():
    # integrate the undamped, unaerodynamic system: the energy 1/2 y'My' + 1/2 y'Ky is constant
    m = make_model(damping_N_m_s_rad=(0.0, 0.0))
    M, C, K = m.structural(OMEGA)
    A = state_matrix(SecondOrder(M, C, K, 0 * M, 0 * M))
    x0 = np.array([0.3, -0.1, 0.02, 0.01])
    for t in (0.1, 1.0, 7.3):
        x = sla.expm(A * t) @ x0
        e0 = 0.5 * x0[:2] @ M @ x0[:2] + 0.5 * x0[2:] @ K @ x0[2:]
        e = 0.5 * x[:2] @ M @ x[:2] + 0.5 * x[2:] @ K @ x[2:]
        assert e == pytest.approx(e0, rel=1e-10)
