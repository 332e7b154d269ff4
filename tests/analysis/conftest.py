"""Analytic 2-DOF whirl models shared by the analysis tests.

Until the simulated rig and the prediction model are wired in, the
extrapolation and calibration are tested against these closed-form models
(figures of the thesis's flexible-pylon demonstrator: pylon-tip inertia about
the pivot I ~ 0.0173 kg m^2, K = 6.01 N m/rad, C = 0.01 N m s/rad, propeller
J1 = 880.01e-6 kg m^2, 2000 rpm).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from whirlrig.base.whirl import amplitude_ratio, classify_whirl

I_KG_M2 = 0.0173
J1_KG_M2 = 880.01e-6
K_NM_RAD = 6.01
C_NMS_RAD = 0.01


class ModalWhirlModel:
    """Frequencies from ``I w^2 -+ J1 Omega w - K = 0``; decay rates linear in V.

    ``sigma_b(V) = -C / (2 I) (1 - V / V_crit)`` (the aerodynamic damping of the
    backward mode falls linearly with V and cancels the structural one at
    ``V_crit``), ``sigma_f(V) = -C / (2 I) (1 + 0.6 V / V_crit)``.
    """

    def __init__(self, v_crit_m_s: float = 11.4, inertia=I_KG_M2, j1=J1_KG_M2, k=K_NM_RAD, c=C_NMS_RAD):
        self.v_crit_m_s = v_crit_m_s
        self.I, self.J1, self.K, self.C = inertia, j1, k, c

    def frequencies_rad_s(self, rpm: float) -> tuple[float, float]:
        g = self.J1 * rpm * 2 * math.pi / 60
        root = math.sqrt(g * g + 4 * self.I * self.K)
        return (-g + root) / (2 * self.I), (g + root) / (2 * self.I)

    def poles(self, v_m_s: float, rpm: float = 2000.0) -> tuple[complex, complex]:
        wb, wf = self.frequencies_rad_s(rpm)
        s0 = -self.C / (2 * self.I)
        return (complex(s0 * (1 - v_m_s / self.v_crit_m_s), wb),
                complex(s0 * (1 + 0.6 * v_m_s / self.v_crit_m_s), wf))

    def modes(self, v_m_s: float, rpm: float = 2000.0) -> list[dict]:
        out = []
        for lam, name in zip(self.poles(v_m_s, rpm), ("backward", "forward")):
            out.append(dict(frequency_hz=lam.imag / (2 * math.pi), damping_ratio=-lam.real / abs(lam), whirl=name))
        return out


class MatrixWhirlModel:
    """Real 2-DOF pylon: ``I q'' + (C + G) q' + K q = 0`` with ``q = (theta, psi)``.

    ``G = J1 Omega [[0, -1], [1, 0]]`` is the gyroscopic sign for which the
    lower mode of a counter-clockwise propeller whirls backward in the
    project's convention (:mod:`whirlrig.base.whirl`; see
    :func:`whirlrig.analysis.signals.whirl_system_from_poles`).
    """

    def __init__(self, inertia=I_KG_M2, j1=J1_KG_M2):
        self.I, self.J1 = inertia, j1

    def modes(self, params: dict, rpm: float) -> list[dict]:
        W = self.J1 * rpm * 2 * math.pi / 60
        M = self.I * np.eye(2)
        C = np.diag([params["C_theta"], params["C_psi"]]) + W * np.array([[0.0, -1.0], [1.0, 0.0]])
        K = np.diag([params["K_theta"], params["K_psi"]])
        Mi = np.linalg.inv(M)
        A = np.block([[np.zeros((2, 2)), np.eye(2)], [-Mi @ K, -Mi @ C]])
        lam, V = np.linalg.eig(A)
        out = []
        for k in np.argsort(lam.imag):
            if lam[k].imag <= 0:
                continue
            whirl = classify_whirl(V[0, k], V[1, k]) if rpm > 0 else "unknown"
            out.append(dict(frequency_hz=lam[k].imag / (2 * math.pi), damping_ratio=-lam[k].real / abs(lam[k]),
                            whirl=whirl, amplitude_ratio=amplitude_ratio(V[0, k], V[1, k])))
        return out


@pytest.fixture
def modal_whirl_model():
    return ModalWhirlModel()


@pytest.fixture
def matrix_whirl_model():
    return MatrixWhirlModel()
