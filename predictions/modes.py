"""Whirl-mode identification and energy quantities (thesis Sections 3.4, 3.5, 3.5.1).

Phase convention (reproduces the thesis's Delta = +90 deg backward, -90 deg forward):
Delta is the phase lag of yaw behind pitch in the real motion, i.e.
arg(theta) - arg(psi) on the eigenvector of the eigenvalue with positive imaginary
part. With the frames of eq. 3.24-3.30 a backward whirl (tip turning clockwise seen
from the front, against the counter-clockwise propeller) has psi lagging theta by a
quarter period. The function lives in :mod:`whirlrig.base.whirl` so that
predictions and measurements share one definition.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..base.whirl import amplitude_ratio, whirl_phase_deg
from .eigen import EigenSolution, SecondOrder

__all__ = ["ModeShape", "pylon_shape", "select_whirl_modes", "whirl_candidates", "amplitude_ratio", "pylon_energy_fraction", "aero_work_per_cycle",
           "whirl_phase_deg"]


@dataclass(frozen=True)
class ModeShape:
    theta: complex
    psi: complex
    phase_deg: float
    amplitude_ratio: float


def pylon_shape(sol: EigenSolution, j: int, n_dof: int, theta_index: int, psi_index: int) -> ModeShape:
    q = sol.right[n_dof:, j]
    th, ps = complex(q[theta_index]), complex(q[psi_index])
    lam = sol.eigenvalues[j]
    if lam.imag < 0:  # describe the same real motion through the conjugate pair
        th, ps = th.conjugate(), ps.conjugate()
    return ModeShape(th, ps, float(whirl_phase_deg(th, ps)), float(amplitude_ratio(th, ps)))


def pylon_energy_fraction(sol: EigenSolution, M: np.ndarray, pylon_idx: tuple[int, int]) -> np.ndarray:
    """Share of each mode's kinetic-energy norm q^H M q carried by the pylon coordinates."""
    n = M.shape[0]
    Q = sol.right[n:, :]
    total = np.real(np.sum(Q.conj() * (M @ Q), axis=0))     # q^H M q per column (a matmul, not a 3-operand einsum)
    idx = list(pylon_idx)
    Qp = Q[idx, :]
    Mp = M[np.ix_(idx, idx)]
    part = np.real(np.sum(Qp.conj() * (Mp @ Qp), axis=0))
    return np.where(total > 0, part / np.where(total > 0, total, 1.0), 0.0)


def aero_work_per_cycle(lam: complex, shape: np.ndarray, sys: SecondOrder, theta_index: int, psi_index: int,
                        n_samples: int = 256) -> tuple[float, float]:
    """Work W_a [J] done on the structure by the aerodynamic forces over one period, and P_a = W_a / T [W].

    Eq. 3.144-3.146 with F_a = -Ca y' - Ka y, for the real modal motion
    y(t) = Re(phi e^{lambda t}), phi scaled so that max(|theta|, |psi|) = 1 rad.
    W_a > 0: the flow feeds the mode (destabilising).
    """
    if lam.imag < 0:
        lam, shape = lam.conjugate(), shape.conjugate()
    w = lam.imag
    if w <= 0:
        return float("nan"), float("nan")
    scale = max(abs(shape[theta_index]), abs(shape[psi_index]))
    if scale == 0:
        return float("nan"), float("nan")
    phi = shape / scale
    T = 2 * np.pi / w
    t = np.linspace(0.0, T, n_samples + 1)
    e = np.exp(lam * t)
    y = np.real(np.outer(phi, e))
    yd = np.real(np.outer(lam * phi, e))
    F = -sys.Ca @ yd - sys.Ka @ y
    p = np.einsum("it,it->t", yd, F)
    W = float(np.trapezoid(p, t))
    return W, W / T


def whirl_candidates(sol: EigenSolution, M: np.ndarray, theta_index: int, psi_index: int,
                     pylon_indices: tuple | None = None) -> np.ndarray:
    """The two oscillatory modes that are the pylon's whirl modes (Section 3.5).

    Two pylon coordinates (the torsion spring): the two with the largest pylon share of the
    kinetic-energy norm. A structure with more coordinates (the beam) has a whirl pair per
    bending pair, all with a large structure share: the whirl modes are the two lowest-frequency
    oscillatory modes whose structure share is at least one half (decided: the first bending
    pair; the blade modes of this propeller are above 200 Hz).
    """
    positive = np.flatnonzero(sol.eigenvalues.imag > 1e-9)
    if positive.size < 2:
        raise ValueError("fewer than two oscillatory modes: no whirl modes to follow")
    if pylon_indices is None or len(pylon_indices) <= 2:
        share = pylon_energy_fraction(sol, M, (theta_index, psi_index))
        return positive[np.argsort(share[positive])[::-1][:2]]
    share = pylon_energy_fraction(sol, M, tuple(pylon_indices))
    big = positive[share[positive] >= 0.5]
    if big.size < 2:
        big = positive[np.argsort(share[positive])[::-1][:2]]
    return big[np.argsort(sol.eigenvalues[big].imag)[:2]]


def select_whirl_modes(sol: EigenSolution, M: np.ndarray, n_dof: int, theta_index: int,
                       psi_index: int, pylon_indices: tuple | None = None) -> tuple[int, int]:
    """Indices (backward, forward) of the two whirl modes in ``sol`` (Section 3.5).

    The whirl modes are :func:`whirl_candidates`; the backward one has the larger phase Delta
    (+90 deg for a circular backward whirl of the thesis's counter-clockwise propeller).
    """
    cand = whirl_candidates(sol, M, theta_index, psi_index, pylon_indices)
    phase = {int(j): pylon_shape(sol, int(j), n_dof, theta_index, psi_index).phase_deg for j in cand}
    backward = int(max(cand, key=lambda j: phase[int(j)]))
    forward = int(min(cand, key=lambda j: phase[int(j)]))
    return backward, forward
