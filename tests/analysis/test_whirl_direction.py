"""The whirl-direction convention (base/whirl.py), pinned by geometry and by a 2-DOF model."""

import math

import numpy as np
import pytest

from whirlrig.base.whirl import amplitude_ratio, classify_whirl, whirl_phase_deg


def _tip_turning_sense(theta: complex, psi: complex) -> float:
    """Sign of the angular momentum of the real tip path (x, y) = (psi, theta) seen from the front.

    Positive: counter-clockwise on the screen (right, up); negative: clockwise.
    """
    t = np.linspace(0, 2 * np.pi, 400, endpoint=False)  # w t over one period
    e = np.exp(1j * t)
    x = np.real(psi * e)
    y = np.real(theta * e)
    dx, dy = np.gradient(x), np.gradient(y)
    return float(np.sum(x * dy - y * dx))


@pytest.mark.parametrize("delta_deg", [90.0, 60.0, 135.0, -90.0, -45.0, -150.0])
def test_phase_is_the_lag_of_yaw_behind_pitch(delta_deg):
    # theta = cos(wt), psi = 0.8 cos(wt - Delta): complex shape (1, 0.8 e^{-i Delta})
    d = math.radians(delta_deg)
    assert whirl_phase_deg(1.0, 0.8 * np.exp(-1j * d)) == pytest.approx(delta_deg, abs=1e-9)
    # a common phase and scale of the shape does not change it
    c = 3.0 * np.exp(1j * 1.234)
    assert whirl_phase_deg(c, c * 0.8 * np.exp(-1j * d)) == pytest.approx(delta_deg, abs=1e-9)


@pytest.mark.parametrize("delta_deg", [90.0, 30.0, 150.0, -90.0, -30.0, -150.0])
def test_backward_means_clockwise_tip_seen_from_front_for_ccw_propeller(delta_deg):
    shape = (1.0, np.exp(-1j * math.radians(delta_deg)))
    clockwise = _tip_turning_sense(*shape) < 0
    assert clockwise == (delta_deg > 0)
    label = classify_whirl(*shape, "ccw_from_front")
    assert label == ("backward" if clockwise else "forward")
    # the other spin sense swaps the labels
    assert classify_whirl(*shape, "cw_from_front") == ("forward" if clockwise else "backward")


def test_unknown_when_planar_or_single_axis():
    assert classify_whirl(1.0, 1.0) == "unknown"              # in phase: a line
    assert classify_whirl(1.0, -1.0) == "unknown"             # anti-phase: a line
    assert classify_whirl(1.0, 0.02j) == "unknown"            # R ~ 0.02: pure pitch
    assert classify_whirl(0.02, 1j) == "unknown"              # pure yaw
    assert classify_whirl(0.0, 1j) == "unknown"
    assert math.isnan(whirl_phase_deg(0.0, 1.0))
    assert amplitude_ratio(1.0, -1j) == pytest.approx(0.5)
    assert amplitude_ratio(3.0, 1.0) == pytest.approx(0.25)


def test_numpy_scalars_accepted_and_bad_arguments_named():
    assert classify_whirl(np.complex128(1.0), np.complex64(-1j)) == "backward"
    with pytest.raises(ValueError, match="rotation"):
        classify_whirl(1.0, -1j, rotation="clockwise")
    with pytest.raises(TypeError, match="theta"):
        whirl_phase_deg("a", 1.0)
    with pytest.raises(ValueError, match="psi"):
        whirl_phase_deg(1.0, float("nan"))
    with pytest.raises(ValueError, match="ratio_limits"):
        classify_whirl(1.0, -1j, ratio_limits=(0.9, 0.1))


def test_lower_mode_of_gyroscopic_pylon_is_backward(matrix_whirl_model):
    """The gyroscopic sign of the test model makes the lower (backward, thesis Section 2.1) mode
    come out backward with Delta = +90 deg, R = 0.5, and the upper one forward with -90 deg."""
    p = dict(K_theta=6.01, K_psi=6.01, C_theta=0.0, C_psi=0.0)
    W = matrix_whirl_model.J1 * 2000 * 2 * np.pi / 60
    I = matrix_whirl_model.I
    G = W * np.array([[0.0, -1.0], [1.0, 0.0]])
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-np.diag([6.01, 6.01]) / I, -G / I]])
    lam, V = np.linalg.eig(A)
    pos = [k for k in np.argsort(lam.imag) if lam[k].imag > 0]
    low, high = pos
    assert whirl_phase_deg(V[0, low], V[1, low]) == pytest.approx(90.0, abs=1e-6)
    assert whirl_phase_deg(V[0, high], V[1, high]) == pytest.approx(-90.0, abs=1e-6)
    assert amplitude_ratio(V[0, low], V[1, low]) == pytest.approx(0.5, abs=1e-9)
    # closed form I w^2 -+ J1 Omega w - K = 0
    wb = (-W + math.sqrt(W * W + 4 * I * 6.01)) / (2 * I)
    assert lam[low].imag == pytest.approx(wb, rel=1e-9)
    modes = matrix_whirl_model.modes(p, 2000.0)
    assert [m["whirl"] for m in modes] == ["backward", "forward"]
