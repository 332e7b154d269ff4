"""State-space form and eigen-analysis with left and right eigenvectors (thesis Sections 3.1.11, 3.3).

State x = [y'; y] (velocities first), so that

    x' = A x,   A = [[-M^-1 C, -M^-1 K], [I, 0]]

(eq. 3.116-3.117; the printed block layout of 3.117 belongs to x = [y; y'],
the equations are the same). Right eigenvectors are normalised to unit
Euclidean norm and the left ones so that Psi^H Phi = I (eq. 3.135), which makes
the orthogonality-check matrices of the mode tracker (eq. 3.149) comparable
from one step to the next.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

__all__ = ["SecondOrder", "StateSpace", "EigenSolution", "state_matrix", "eigen"]


@dataclass(frozen=True)
class SecondOrder:
    """Time-invariant second-order system M y'' + (C + Ca) y' + (K + Ka) y = 0 (after MBC).

    C includes structural damping and the gyroscopic/Coriolis terms, K the structural
    stiffness (elastic, prestress, spin softening). Ca and Ka are the aerodynamic damping and
    stiffness as they appear on the left-hand side (eq. 3.87, 3.94-3.95).
    """

    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    Ca: np.ndarray
    Ka: np.ndarray

    @property
    def n_dof(self) -> int:
        return int(self.M.shape[0])


@dataclass(frozen=True)
class StateSpace:
    """x' = A x with x = [y'; y]; ``theta_index``/``psi_index`` index y (pylon pitch and yaw [rad])."""

    A: np.ndarray
    n_dof: int
    theta_index: int
    psi_index: int
    v_m_s: float
    omega_rad_s: float
    system: SecondOrder
    pylon_indices: tuple | None = None     # the supporting structure's coordinates in y (None: theta, psi)


def state_matrix(sys: SecondOrder) -> np.ndarray:
    n = sys.n_dof
    Minv_C = np.linalg.solve(sys.M, sys.C + sys.Ca)
    Minv_K = np.linalg.solve(sys.M, sys.K + sys.Ka)
    A = np.zeros((2 * n, 2 * n))
    A[:n, :n] = -Minv_C
    A[:n, n:] = -Minv_K
    A[n:, :n] = np.eye(n)
    return A


@dataclass(frozen=True)
class EigenSolution:
    """Eigenvalues (m,) [1/s]; right (2n, m) unit-norm; left (2n, m) with left^H right = I."""

    eigenvalues: np.ndarray
    right: np.ndarray
    left: np.ndarray

    @property
    def frequency_hz(self) -> np.ndarray:
        return self.eigenvalues.imag / (2 * np.pi)

    @property
    def damping_ratio(self) -> np.ndarray:
        lam = self.eigenvalues
        mag = np.abs(lam)
        return np.where(mag > 0, -lam.real / np.where(mag > 0, mag, 1.0), 0.0)


def eigen(A: np.ndarray) -> EigenSolution:
    """All eigenvalues of A with bi-orthonormal left/right eigenvectors, sorted by signed frequency."""
    lam, vl, vr = sla.eig(A, left=True, right=True)
    order = np.lexsort((lam.real, lam.imag))
    lam, vl, vr = lam[order], vl[:, order], vr[:, order]
    vr = vr / np.linalg.norm(vr, axis=0, keepdims=True)
    d = np.einsum("ij,ij->j", vl.conj(), vr)          # psi_j^H phi_j
    small = np.abs(d) < 1e-300
    if np.any(small):  # defective (repeated) eigenvalue: fall back to the inverse
        vl = np.linalg.inv(vr).conj().T
    else:
        vl = vl / d.conj()[None, :]
    return EigenSolution(lam, vr, vl)
