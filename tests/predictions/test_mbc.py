"""Multi-blade coordinates (Section 3.1.11): the transformed flexible model is time invariant,
and with no damping and no aerodynamics it is a conservative gyroscopic system."""

import numpy as np
import pytest

from whirlrig.predictions.eigen import eigen
from whirlrig.predictions.mbc import MBC, mbc_harmonics, mbc_matrix, transform_second_order
from whirlrig.predictions.model import build_model, rpm_to_rad_s
from whirlrig.base.config import load_rig

NO_DAMPING = ["pylon.damping_pitch_N_m_s_rad=0", "pylon.damping_yaw_N_m_s_rad=0",
              "propeller.blade_damping.traction_N_s_m2=0", "propeller.blade_damping.flexion_N_s_m2=0",
              "propeller.blade_damping.torsion_N_s=0"]

CASES = [  # (config, overrides, airspeed): N = 3 (demonstrator, BEMT, polars) and N = 4, 5 (Table 3.1 rotor)
    ("flexible_pylon", [], 11.0),
    ("gaudemaris_test_case", [], 150.0),
    ("gaudemaris_test_case", ["propeller.blades=5", "model.shape_functions.in_plane_h=2"], 150.0),
]


def _model(config, overrides, aero=True):
    rig = load_rig(config, overrides)
    return rig, build_model(rig, flexible=True, aero=aero)


@pytest.mark.parametrize("config, overrides, v", CASES)
def test_transformed_matrices_do_not_depend_on_azimuth(config, overrides, v):
    rig, m = _model(config, overrides)
    core = m.core
    om = rpm_to_rad_s(rig.operating.rotor_speed_rpm)
    inflow = core.inflow_fn(v, om)
    ref = core.structural(om, 0.0) + core.aero(v, om, inflow, 0.0)[:2]
    for az in (0.9, 2.4):
        got = core.structural(om, az) + core.aero(v, om, inflow, az)[:2]
        for name, a, b in zip(("M", "C", "K", "Ca", "Ka"), got, ref):
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-9 * np.abs(b).max(), err_msg=name)
    # while the y-space matrices do depend on it (the test is not vacuous)
    My0, _, _ = core.structural_y(om, 0.0)
    My1, _, _ = core.structural_y(om, 0.9)
    assert np.abs(My1 - My0).max() > 1e-3 * np.abs(My0).max()


@pytest.mark.parametrize("config, overrides, v", CASES)
def test_undamped_structure_is_conservative(config, overrides, v):
    rig, m = _model(config, overrides + NO_DAMPING, aero=False)
    om = rpm_to_rad_s(rig.operating.rotor_speed_rpm)
    M, C, K = m.core.structural(om)
    # after MBC a time-invariant Lagrangian system: M, K symmetric, the velocity terms skew
    np.testing.assert_allclose(M, M.T, atol=1e-14 * np.abs(M).max())
    np.testing.assert_allclose(C, -C.T, atol=1e-12 * np.abs(C).max())
    np.testing.assert_allclose(K, K.T, atol=1e-9 * np.abs(K).max())
    lam = eigen(m.state_space(v, om).A).eigenvalues
    assert np.all(np.abs(lam.real) < 1e-9 * np.abs(lam))
    assert np.all(np.abs(lam) > 1.0)     # no rigid-body or divergent mode hides behind the ratio


def test_damping_makes_every_mode_decay():
    rig, m = _model("flexible_pylon", [], aero=False)
    om = rpm_to_rad_s(2000)
    lam = eigen(m.state_space(0.0, om).A).eigenvalues
    assert np.all(lam.real < 0)


@pytest.mark.parametrize("n_blades", [3, 4, 5, 6, 7])
def test_mbc_matrix_inverse_and_derivatives(n_blades):
    az, h = 0.37, 1e-6
    X = mbc_matrix(n_blades, 1, 0, az)
    # T^-1 = D T^T with D = diag(1/N, 2/N, ..., [1/N]) (eq. 3.97-3.100)
    d = np.array([1.0 if k in ("0", "d") else 2.0 for _, k in mbc_harmonics(n_blades)]) / n_blades
    np.testing.assert_allclose(np.diag(d) @ X.T @ X, np.eye(n_blades), atol=1e-13)
    fd1 = (mbc_matrix(n_blades, 1, 0, az + h) - mbc_matrix(n_blades, 1, 0, az - h)) / (2 * h)
    np.testing.assert_allclose(mbc_matrix(n_blades, 1, 0, az, 1), fd1, atol=1e-8)
    fd2 = (mbc_matrix(n_blades, 1, 0, az + 1e-4) - 2 * X + mbc_matrix(n_blades, 1, 0, az - 1e-4)) / 1e-8
    np.testing.assert_allclose(mbc_matrix(n_blades, 1, 0, az, 2), fd2, atol=1e-5)
    # the differential coordinate exists for even N only (eq. 3.100)
    assert (mbc_harmonics(n_blades)[-1][1] == "d") == (n_blades % 2 == 0)


def test_fewer_than_three_blades_are_refused():
    with pytest.raises(ValueError, match="N >= 3"):
        mbc_harmonics(2)
    from whirlrig.base.errors import ModelError

    with pytest.raises(ModelError, match="N >= 3"):
        build_model(load_rig("gaudemaris_test_case", ["propeller.blades=2"]), flexible=True)


def test_transform_of_a_rotating_frame_oscillator_shifts_by_omega():
    # one coordinate per blade, each an oscillator of frequency w in its rotating frame:
    # the cyclic coordinates then oscillate at w +- Omega in the fixed frame (the MBC textbook case)
    N, w, om = 4, 5.0, 1.7
    mbc = MBC(N, 1, 0)
    T, Td, Tdd = mbc.matrices(0.3, om)
    M = np.eye(N)
    K = w**2 * np.eye(N)
    Mm, Cm, Km = transform_second_order(T, Td, Tdd, M, np.zeros((N, N)), K)
    A = np.block([[-np.linalg.solve(Mm, Cm), -np.linalg.solve(Mm, Km)], [np.eye(N), np.zeros((N, N))]])
    f = np.sort(np.abs(np.linalg.eigvals(A).imag))
    expected = np.sort(np.abs([w, w, w - om, w - om, w + om, w + om, w, w]))
    np.testing.assert_allclose(f, expected, rtol=1e-10)
