"""The free response in a window fitted with the noise its turbulence response really is.

The least-squares fit of damped exponentials (:mod:`whirlrig.analysis.refine`) weighs every
sample alike, right for white noise. Under turbulence the residual is each mode's forced
response - a narrow peak at the mode - plus the white floor, and the unweighted fit is not
efficient (its std 1.5-1.7 times the bound on simulated taps on ambient response).
:func:`whitened_fit` is the generalised least squares with the fit's own noise model (that of
:func:`whirlrig.analysis.uncertainty.forced_decay_std`): per mode a circular complex
Ornstein-Uhlenbeck process at its pole with the fitted forced variance on its unit shape, plus the
white floor per channel. The covariance is ``Sigma = D + U Q U^T``: ``D`` the white floor, ``U``
the shapes, ``Q`` the modal states' covariance over the window, whose inverse is block-tridiagonal
(a Markov chain); by Woodbury ``Sigma^-1 v = D^-1 v - D^-1 U M^-1 U^T D^-1 v`` with
``M = Q^-1 + U^T D^-1 U`` banded, factored once (:func:`scipy.linalg.cholesky_banded`). Gauss-Newton
on ``r^T Sigma^-1 r`` with the model's analytic Jacobian; the std is the exact Gaussian Fisher
information ``J^T Sigma^-1 J`` of the model in that noise.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from scipy.linalg import cho_solve_banded, cholesky_banded

from .uncertainty import ModalStd, _jacobian, modal_std_from_covariance, n_poly, poly_columns

__all__ = ["whitened_fit", "ForcedNoise"]


class ForcedNoise:
    """``Sigma^-1`` of the forced-plus-white noise over a window (module docstring)."""

    def __init__(self, n: int, dt: float, lambdas: np.ndarray, shapes: np.ndarray, forced_variance: np.ndarray,
                 noise_var: np.ndarray):
        keep = [k for k, q in enumerate(forced_variance) if q > 0]
        L = shapes.shape[1]
        self.n, self.L, self.dinv = n, L, 1.0 / np.asarray(noise_var, float)
        s = 2 * len(keep)
        self.s = s
        U = np.zeros((L, s))
        A = np.zeros((s, s))
        Ginv = np.zeros((s, s))
        Pinv = np.zeros((s, s))
        for j, k in enumerate(keep):
            u, q = shapes[k], float(forced_variance[k])
            U[:, 2 * j], U[:, 2 * j + 1] = u.real, -u.imag      # Re(u zeta) = Re u Re zeta - Im u Im zeta
            rho = np.exp(complex(-abs(lambdas[k].real), lambdas[k].imag) * dt)
            A[2 * j:2 * j + 2, 2 * j:2 * j + 2] = [[rho.real, -rho.imag], [rho.imag, rho.real]]
            Ginv[2 * j:2 * j + 2, 2 * j:2 * j + 2] = np.eye(2) * 2 / (q * (1 - abs(rho) ** 2))
            Pinv[2 * j:2 * j + 2, 2 * j:2 * j + 2] = np.eye(2) * 2 / q
        self.U = U
        if s == 0:
            return
        UDU = U.T @ (self.dinv[:, None] * U)
        AGA = A.T @ Ginv @ A
        off = -Ginv @ A                                # block (t+1, t)
        diag = np.repeat((Ginv + AGA + UDU)[None], n, axis=0)
        diag[0] = Pinv + AGA + UDU
        diag[-1] = Ginv + UDU
        # upper banded storage of the (s n) x (s n) matrix, bandwidth 2s - 1
        bw = 2 * s - 1
        ab = np.zeros((bw + 1, s * n))
        for i in range(s):
            for j in range(i, s):               # diagonal blocks (upper part)
                ab[bw - (j - i), np.arange(n) * s + j] = diag[:, i, j]
            for j in range(s):                  # block (t, t+1) = off^T: row t*s+i, column (t+1)*s+j
                d = s + j - i
                if 0 < d <= bw:
                    ab[bw - d, np.arange(1, n) * s + j] = off[j, i]
        self.chol = cholesky_banded(ab)

    def solve(self, v: np.ndarray) -> np.ndarray:
        """``Sigma^-1 v`` for ``v`` (L, N, m)."""
        w = self.dinv[:, None, None] * v
        if self.s == 0:
            return w
        m = v.shape[2]
        b = (self.U.T @ w.reshape(self.L, -1)).reshape(self.s, self.n, m).transpose(1, 0, 2).reshape(self.n * self.s, m)
        z = cho_solve_banded((self.chol, False), b).reshape(self.n, self.s, m).transpose(1, 0, 2).reshape(self.s, -1)
        return w - self.dinv[:, None, None] * (self.U @ z).reshape(self.L, self.n, m)


def whitened_fit(t_s: np.ndarray, y: np.ndarray, lambdas0: Sequence[complex], amplitudes: np.ndarray,
                 offsets: np.ndarray | None, forced_variance: Sequence[float], noise_var: Sequence[float],
                 k_poly, n_iter: int = 8) -> tuple[np.ndarray, np.ndarray, list[ModalStd], dict]:
    """Generalised least squares of the window (module docstring), started at the unweighted fit
    (``lambdas0``, ``amplitudes`` (K, L), ``offsets``): ``(lambdas, amplitudes, [ModalStd], info)``."""
    t = np.asarray(t_s, float)
    tt = t - t[0]
    y = np.atleast_2d(np.asarray(y, float))
    L, N = y.shape
    lam0 = np.asarray(lambdas0, complex)
    lam = lam0.copy()
    K = lam.size
    amps = np.asarray(amplitudes, complex).reshape(K, L).copy()
    kp = n_poly(k_poly)
    d = np.zeros((L, kp)) if offsets is None else np.asarray(offsets, float).reshape(L, -1)[:, :kp]
    shapes = amps / np.maximum(np.linalg.norm(amps, axis=1, keepdims=True), 1e-300)
    dt = float(np.median(np.diff(tt)))
    noise = ForcedNoise(N, dt, lam, shapes, np.asarray(forced_variance, float), np.asarray(noise_var, float))
    Pc = poly_columns(tt, kp)

    def residual(lam, amps, d):
        E = np.exp(np.outer(tt, lam))
        return y - np.real(amps.T @ E.T) - d @ Pc.T

    def unpack(x):
        lam_ = x[0:2 * K:2] + 1j * x[1:2 * K:2]
        ab = x[2 * K:2 * K + 2 * K * L].reshape(L, K, 2)
        amps_ = (ab[:, :, 0] + 1j * ab[:, :, 1]).T
        d_ = x[2 * K + 2 * K * L:].reshape(L, kp)
        return lam_, amps_, d_

    def pack(lam, amps, d):
        ab = np.stack([amps.T.real, amps.T.imag], axis=2).reshape(-1)
        return np.concatenate([np.column_stack([lam.real, lam.imag]).reshape(-1), ab, d.reshape(-1)])

    x = pack(lam, amps, d)
    r = residual(lam, amps, d)
    cost = float(np.sum(r * noise.solve(r[:, :, None])[:, :, 0]))
    cost0 = cost
    n_var = 2 * K + 2 * K * L                                   # the drift columns do not change: solved once
    S_drift = []

    def solved(J):
        """``Sigma^-1 J``, the drift columns (which no step changes) solved on the first call only."""
        if not S_drift:
            S_drift.append(noise.solve(J[:, :, n_var:]))
        return np.concatenate([noise.solve(J[:, :, :n_var]), S_drift[0]], axis=2)

    for _ in range(n_iter):
        J = _jacobian(tt, lam, amps, kp)                         # (L, N, P)
        SJ = solved(J)
        Jf, SJf = J.reshape(-1, J.shape[2]), SJ.reshape(-1, J.shape[2])
        H = Jf.T @ SJf
        g = SJf.T @ r.reshape(-1)
        sc = np.sqrt(np.maximum(np.diag(H), 1e-300))
        step = np.linalg.lstsq(H / np.outer(sc, sc), g / sc, rcond=None)[0] / sc
        for _half in range(6):
            x_new = x + step
            lam_n, amps_n, d_n = unpack(x_new)
            # a step is tried only while the poles stay near the start (decaying, within 2 % in
            # frequency): the weighted fit refines the unweighted one, it does not wander off
            near = np.all(lam_n.real < 0) and np.all(np.abs(lam_n.imag / lam0.imag - 1) < 0.02)
            c_n = math.inf
            if near:
                with np.errstate(all="ignore"):
                    r_n = residual(lam_n, amps_n, d_n)
                if np.all(np.isfinite(r_n)):
                    c_n = float(np.sum(r_n * noise.solve(r_n[:, :, None])[:, :, 0]))
            if c_n <= cost:
                break
            step = 0.5 * step
        else:
            break
        converged = cost - c_n < 1e-6 * max(cost, 1e-300)   # far below a std's worth
        x, lam, amps, d, r, cost = x_new, lam_n, amps_n, d_n, r_n, c_n
        if converged:
            break
    J = _jacobian(tt, lam, amps, kp)
    H = J.reshape(-1, J.shape[2]).T @ solved(J).reshape(-1, J.shape[2])
    cov = np.linalg.pinv(H)
    n_par = H.shape[0]
    info = dict(cost_start=cost0, cost=cost, cost_per_dof=cost / max(L * N - n_par, 1), n_states=noise.s)
    return lam, amps, modal_std_from_covariance(lam, cov[:2 * K, :2 * K]), info
