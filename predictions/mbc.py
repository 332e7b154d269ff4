"""Multi-blade coordinates (Coleman transform) of thesis Section 3.1.11, eq. 3.97-3.117.

For N >= 3 identical, equally spaced blades the rotating blade coordinates q_n^k
(blade n, shape function k) are replaced by the non-rotating ones

    q_n = xi_0 + sum_{i=1}^{K} (xi_ic cos(i alpha_n) + xi_is sin(i alpha_n)) [+ xi_d (-1)^n]

(eq. 3.101 generalised; K = (N-1)/2 for odd N, (N-2)/2 for even N, and the
differential coordinate xi_d = xi_{N/2} of eq. 3.100 only for even N), with
alpha_n = (n-1) 2 pi / N + Omega t (eq. 3.26). The pylon coordinates (theta, psi)
are not transformed.

Ordering (eq. 3.102-3.107): y = (q_1, t_1, ..., q_N, t_N, theta, psi) by blade;
xi = (xi^1, ..., xi^{n_b}, theta, psi) by shape function, each xi^k holding the N
multi-blade coordinates (xi_0, xi_1c, xi_1s, ..., [xi_d]). y = T(t) xi with
T = Q X_tot (eq. 3.107).

The transformed equations (eq. 3.108-3.111) are premultiplied by T^T like the
thesis; T^{-1} = D T^T with a constant diagonal D, so the result is time
invariant exactly when the T^{-1} form is, and T^T keeps M symmetric.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["MBC", "mbc_harmonics", "mbc_matrix", "transform_second_order"]


def mbc_harmonics(n_blades: int) -> list[tuple[int, str]]:
    """The multi-blade coordinates of one blade coordinate: [(0, '0'), (1, 'c'), (1, 's'), ..., (N/2, 'd')]."""
    N = int(n_blades)
    if N < 3:
        raise ValueError(f"the multi-blade transformation needs N >= 3 blades (got {N}): "
                         "with fewer blades the transformed system stays periodic (Section 3.1.11)")
    K = (N - 1) // 2 if N % 2 else (N - 2) // 2
    out = [(0, "0")]
    for i in range(1, K + 1):
        out += [(i, "c"), (i, "s")]
    if N % 2 == 0:
        out.append((N // 2, "d"))
    return out


def _x_matrix(n_blades: int, azimuth: float, derivative: int) -> np.ndarray:
    """X(t) of eq. 3.105 (row n: blade n, columns: MBC coordinates) and its azimuth derivatives."""
    N = int(n_blades)
    alpha = azimuth + 2.0 * np.pi * np.arange(N) / N
    cols = []
    for i, kind in mbc_harmonics(N):
        if kind == "0":
            c = np.ones(N) if derivative == 0 else np.zeros(N)
        elif kind == "d":
            c = (-1.0) ** np.arange(1, N + 1) if derivative == 0 else np.zeros(N)
        else:
            phase = i * alpha + (0.0 if kind == "c" else -0.5 * np.pi)   # sin x = cos(x - pi/2)
            c = (i ** derivative) * np.cos(phase + derivative * 0.5 * np.pi)
        cols.append(c)
    return np.stack(cols, axis=1)


def mbc_matrix(n_blades: int, n_per_blade: int, n_fixed: int, azimuth: float, derivative: int = 0) -> np.ndarray:
    """T(t) = Q X_tot (eq. 3.107) or its derivative with respect to the azimuth Omega t.

    The time derivatives of eq. 3.112-3.114 are Omega * mbc_matrix(..., 1) and
    Omega^2 * mbc_matrix(..., 2).
    """
    N, nb = int(n_blades), int(n_per_blade)
    X = _x_matrix(N, azimuth, derivative)
    T = np.zeros((N * nb + n_fixed, N * nb + n_fixed))
    # y index n*nb + k  <-  xi index k*N + j
    for k in range(nb):
        T[k: N * nb: nb, k * N: (k + 1) * N] = X
    if derivative == 0 and n_fixed:
        T[N * nb:, N * nb:] = np.eye(n_fixed)
    return T


@dataclass(frozen=True)
class MBC:
    """The transformation for one rotor: T, dT/dt, d2T/dt2 at an azimuth and rotor speed."""

    n_blades: int
    n_per_blade: int
    n_fixed: int = 2

    def matrices(self, azimuth: float, omega_rad_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        T = mbc_matrix(self.n_blades, self.n_per_blade, self.n_fixed, azimuth, 0)
        Td = omega_rad_s * mbc_matrix(self.n_blades, self.n_per_blade, self.n_fixed, azimuth, 1)
        Tdd = omega_rad_s**2 * mbc_matrix(self.n_blades, self.n_per_blade, self.n_fixed, azimuth, 2)
        return T, Td, Tdd

    def names(self, blade_names: list[str], fixed_names: list[str]) -> list[str]:
        h = mbc_harmonics(self.n_blades)
        out = []
        for b in blade_names:
            for i, kind in h:
                out.append(f"{b}_{'0' if kind == '0' else ('d' if kind == 'd' else f'{i}{kind}')}")
        return out + list(fixed_names)


def transform_second_order(T, Td, Tdd, M, C, K):
    """Eq. 3.109-3.111: M_MBC = T^T M T, C_MBC = 2 T^T M T' + T^T C T,
    K_MBC = T^T M T'' + T^T C T' + T^T K T (C and K as the total y-space damping and stiffness)."""
    TtM = T.T @ M
    TtC = T.T @ C
    return TtM @ T, 2.0 * TtM @ Td + TtC @ T, TtM @ Tdd + TtC @ Td + T.T @ K @ T
