"""Vector autoregression of a record: modal poles of any sign with the std of their own likelihood.

A linear structure driven by turbulence is, sampled, ``x_{n+1} = A x_n + w_n``; its measured
channels follow a vector ARMA model, which a vector autoregression of order ``p``,
``y_n = c + sum_{i=1..p} A_i y_{n-i} + e_n``, approximates (the higher ``p``, the closer, the
measurement noise being the moving-average part). Its least squares is the conditional Gaussian
likelihood of the record given its first ``p`` samples: it needs no stationarity (a growing mode
is ``|mu| > 1``, its forced response grows with it and is still the innovations' response), a tap
is the state the recursion starts from (the tap's own samples, where the innovation is the pulse,
are left out of the regression: ``exclude``) and the ambient response around a tap is used with
it. The poles are the eigenvalues ``mu`` of the companion matrix, ``lambda = fs ln mu``; their
covariance is that of the coefficients (``Sigma_e kron (X^T X)^-1``) through the eigenvalue's
first derivative ``d mu = w^H dC v / w^H v`` (left and right eigenvectors).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .uncertainty import modal_std_from_covariance

__all__ = ["ArPole", "var_poles"]


@dataclass(frozen=True)
class ArPole:
    """A pole of the autoregression with the std of its frequency and damping ratio."""

    lam: complex
    frequency_std_hz: float
    damping_ratio_std: float

    @property
    def frequency_hz(self) -> float:
        return self.lam.imag / (2 * math.pi)

    @property
    def damping_ratio(self) -> float:
        return -self.lam.real / abs(self.lam)


def _regression(y: np.ndarray, p: int, exclude: np.ndarray | None):
    L, N = y.shape
    rows = np.arange(p, N)
    if exclude is not None:
        bad = np.zeros(N, bool)
        bad[exclude] = True
        # a row whose target or any of its lags is an excluded sample is left out
        win = np.convolve(bad.astype(float), np.ones(p + 1), mode="full")[:N] > 0
        rows = rows[~win[rows]]
    X = np.concatenate([y[:, rows - i].T for i in range(1, p + 1)] + [np.ones((rows.size, 1))], axis=1)
    return X, y[:, rows].T


def var_poles(y: np.ndarray, fs_hz: float, order: int, *, exclude: np.ndarray | None = None,
              band_hz: tuple[float, float] | None = None) -> list[ArPole]:
    """The oscillatory poles of an order-``order`` vector autoregression of ``y`` (channels, N)
    sampled at ``fs_hz``, with their std (module docstring); ``exclude``: sample indices left out
    of the regression with the rows that lag them; ``band_hz``: keep poles in this band."""
    y = np.atleast_2d(np.asarray(y, float))
    L, _ = y.shape
    p = int(order)
    X, Y = _regression(y, p, exclude)
    if X.shape[0] < 4 * X.shape[1]:
        raise ValueError(f"{X.shape[0]} regression rows for {X.shape[1]} coefficients: the record is too short "
                         f"for order {p}")
    scale = np.maximum(np.linalg.norm(X, axis=0), 1e-300)
    coef = np.linalg.lstsq(X / scale, Y, rcond=None)[0] / scale[:, None]      # (pL+1, L)
    E = Y - X @ coef
    Se = E.T @ E / max(X.shape[0] - X.shape[1], 1)
    G = np.linalg.pinv((X / scale).T @ (X / scale)) / np.outer(scale, scale)  # (X^T X)^-1
    n = p * L
    C = np.zeros((n, n))
    C[:L] = coef[:n].T                       # y_n = sum_i A_i y_{n-i}: block row 0 = [A_1 ... A_p]
    C[L:, :-L] = np.eye(n - L)
    mu, V = np.linalg.eig(C)
    W = np.linalg.inv(V)                     # rows: left eigenvectors (w^H V = e_k)
    out = []
    for k in np.flatnonzero(mu.imag > 0):
        lam = complex(np.log(mu[k]) * fs_hz)
        if band_hz is not None and not (band_hz[0] <= lam.imag / (2 * math.pi) <= band_hz[1]):
            continue
        # d mu = sum_{r<L, j<n} W[k, r] dC[r, j] V[j, k]; dC[r, j] = d coef[j, r]
        g = np.outer(V[:n, k], W[k, :L])     # (n, L): derivative of mu by coef[j, r]
        # cov(coef[:, r], coef[:, s]) = Se[r, s] G
        gr = g.T                             # (L, n)
        Gn = G[:n, :n]
        # variance of the real and imaginary parts of d mu
        cov = np.zeros((2, 2))
        for part_a, fa in enumerate((np.real, np.imag)):
            for part_b, fb in enumerate((np.real, np.imag)):
                a, b = fa(gr), fb(gr)
                cov[part_a, part_b] = float(np.einsum("rs,ri,ij,sj->", Se, a, Gn, b))
        # lambda = fs ln mu: d lambda = fs d mu / mu
        J = fs_hz * np.array([[(1 / mu[k]).real, -(1 / mu[k]).imag], [(1 / mu[k]).imag, (1 / mu[k]).real]])
        std = modal_std_from_covariance([lam], J @ cov @ J.T)[0]     # cov of (Re lambda, Im lambda)
        out.append(ArPole(lam, std.frequency_std_hz, std.damping_ratio_std))
    return sorted(out, key=lambda a: a.frequency_hz)
