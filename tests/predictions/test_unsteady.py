"""Theodorsen's lift deficiency on the blade sections (predictions/unsteady.py)."""

import math

import numpy as np
import pytest

from whirlrig.base.config import load_rig
from whirlrig.base.errors import ModelError
from whirlrig.predictions.model import build_model, rpm_to_rad_s
from whirlrig.predictions.rigid import blade_rotation, hub_aero_matrices
from whirlrig.predictions.unsteady import (_J, circulatory_derivatives, reduced_frequency, theodorsen,
                                           unsteady_hub_aero_matrices)

OMEGA = rpm_to_rad_s(2000)


def test_theodorsen_limits_and_table():
    assert theodorsen(np.array([0.0]))[0] == 1.0
    assert abs(theodorsen(np.array([200.0]))[0] - 0.5) < 2e-3
    # Theodorsen's table (Bisplinghoff, Ashley & Halfman, Table 5-1): k = 0.1: F = 0.8319, G = -0.1723
    c = theodorsen(np.array([0.1]))[0]
    assert abs(c.real - 0.8319) < 1e-3 and abs(c.imag + 0.1723) < 1e-3
    # small k: C = 1 - pi k / 2 + O(k^2 ln k) on the real part
    k = 1e-4
    assert abs(theodorsen(np.array([k]))[0].real - (1 - math.pi * k / 2)) < 1e-5


@pytest.fixture(scope="module")
def inflow():
    m = build_model(load_rig("flexible_pylon"), flexible=False)
    return m.core, m.core.inflow_fn(9.0, OMEGA)


def test_quasi_steady_limit(inflow):
    core, inf = inflow
    Cq, Kq, _ = hub_aero_matrices(inf, core.weights_m, 3, 9.0)
    errs = []
    for nu in (100.0, 1.0, 1e-4):
        Cu, Ku, _ = unsteady_hub_aero_matrices(inf, core.weights_m, 3, 9.0, nu)
        errs.append(max(np.abs(Cu - Cq).max() / np.abs(Cq).max(), np.abs(Ku - Kq).max() / np.abs(Kq).max()))
    assert errs[0] > errs[1] > errs[2] and errs[2] < 1e-4
    # the circulatory part is the rank-one angle-of-attack term of Z: removing it leaves no lift-slope term
    Za = circulatory_derivatives(inf)
    assert np.linalg.matrix_rank(Za[10]) == 1
    # the blade sections see k of about 0.08-0.1 at 0.75 R (issue 11)
    k = reduced_frequency(inf, OMEGA)
    i = int(np.argmin(np.abs(inf.r_m - 0.15)))
    assert 0.06 < k[i] < 0.12


@pytest.mark.parametrize("whirl_rad_s", [-14.0, 22.0])   # backward, forward whirl of the hub
def test_lag_operator_is_the_rotating_frame_time_lag(whirl_rad_s):
    """For a circular whirl, delaying each blade's circulatory lift by -arg C / nu in the rotating frame (nu =
    |omega - Omega|) gives the hub force Re C F_qs - Im C J F_qs that the model uses, for both directions."""
    uP, uT = 12.0, 30.0
    d = np.array([uP, 0.0, uT])
    Za = -np.outer(d, d) / math.hypot(uP, uT)
    C = 0.83 - 0.17j
    nu = abs(whirl_rad_s - OMEGA)
    tau = -np.angle(C) / nu

    def du(t):       # zeta = z + i y = exp(i w t): spin-positive plane (the rotor turns from z1 to y1)
        z = np.exp(1j * whirl_rad_s * t)
        return np.array([0.0, z.imag, z.real])

    for t in (0.0123, 0.377):
        lag = sum(abs(C) * blade_rotation(OMEGA * t + 2 * math.pi * n / 3) @ Za
                  @ blade_rotation(OMEGA * (t - tau) + 2 * math.pi * n / 3).T @ du(t - tau) for n in range(3))
        qs = sum(blade_rotation(OMEGA * t + 2 * math.pi * n / 3) @ Za
                 @ blade_rotation(OMEGA * t + 2 * math.pi * n / 3).T @ du(t) for n in range(3))
        assert np.allclose(lag[1:], C.real * qs[1:] - C.imag * (_J @ qs[1:]), atol=1e-9)


def test_option_on_the_models():
    rig = load_rig("flexible_pylon", ["aero.unsteady_lift=theodorsen"])
    with pytest.raises(ModelError, match="rigid-blade"):
        build_model(rig)                       # flexible blades: not built
    qs = build_model(load_rig("flexible_pylon"), flexible=False)
    un = build_model(rig, flexible=False)
    a, b = qs.state_space(9.0, OMEGA).system, un.state_space(9.0, OMEGA).system
    assert np.allclose(a.M, b.M) and np.allclose(a.K, b.K)
    assert 0.01 < np.abs(b.Ka - a.Ka).max() / np.abs(a.Ka).max() < 0.5


def test_predicted_tap_peak_against_the_twin():
    """The predicted band-passed peak of a tap equals what the twin's accelerations give, and scales with
    the impulse (what a plan needs to size a tap in force)."""
    from scipy.signal import butter, sosfilt

    from whirlrig.drivers.sim.whirl import WhirlDynamics
    from whirlrig.predictions.taps import predicted_tap_peak

    m = build_model(load_rig("flexible_pylon", ["pylon.model=beam"]), flexible=False)
    r = predicted_tap_peak(m, 7.0, OMEGA, 0.004)
    r2 = predicted_tap_peak(m, 7.0, OMEGA, 0.008)
    assert r2.peak_rad_s2 == pytest.approx(2 * r.peak_rad_s2, rel=1e-9)
    w = WhirlDynamics(m, 0.002, amplitude_limit_rad=None)
    w.set_operating_point(7.0, 2000.0)
    w.impulse(0.004, 0.004, 0.01)
    acc = np.concatenate([w.run_block(np.zeros((50, 2))) for _ in range(40)])
    y = sosfilt(butter(2, [0.5, 8.0], btype="bandpass", fs=500, output="sos"), acc, axis=0)
    assert np.abs(y).max() == pytest.approx(r.peak_rad_s2, rel=0.02)
    assert r.peak_rad_s2 < 10.0                 # the demonstrator plan's limit: the default tap stays below
