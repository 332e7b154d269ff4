"""The std of an ambient mode from the Whittle Fisher information of its neighbourhood.

For a mode identified in a stationary (turbulence-driven) record, the information about its
decay rate and frequency is in the shape of its spectral peak. Along the mode's shape ``phi`` the
record is a scalar complex process ``z_n = phi^H y_n / |phi|`` whose expected DFT ordinates near
the peak are, exactly for a finite record of ``N`` samples (:mod:`whirlrig.analysis.bounds`),

    E |Z_j|^2 = N n + q N (1 + 2 Re h(rho e^{-i w_j})),   h(x) = sum_{m=1}^{N-1} (1 - m / N) x^m,

with ``rho = e^{lambda dt}``: the modal coordinate an Ornstein-Uhlenbeck process of variance ``q``
(the mode driven by broadband turbulence) over a locally flat background ``n`` (measurement noise,
the feed-through of an accelerometer, the skirts of other modes). Steps of :func:`ambient_mode_std`:

1. the periodogram of ``z`` over the bins within ``W`` of the peak, ``W`` = 30 half-power
   bandwidths or 40 bins, at most 1 Hz and 40 % of the frequency;
2. ``q`` and ``n`` by a twice-reweighted least-squares fit with the identified pole fixed (the
   model is linear in them);
3. the Fisher information of ``(sigma, omega, q, n)``, ``F_ab = sum_j dE_j/da dE_j/db / E_j^2``
   (periodogram ordinates exponential with mean ``E_j``), inverted; the frequency and
   damping-ratio std by the delta method.

For ``|sigma| T >> 1`` and a peak far above the background this is the Ornstein-Uhlenbeck limit
``var(sigma) = |sigma| / T``; for a mode narrower than a bin (``|sigma| T < 1``) the finite-record
expectation makes it smaller (about 0.6 of that at ``|sigma| T = 0.4``), as the bound of the whole
record is (:func:`whirlrig.analysis.simulate.record_bounds`). The covariance-driven subspace
estimates scatter at 1.0-1.1 times this bound on the synthetic ambient records
(``tests/analysis/test_near_flutter_set.py``), so it is reported as their std.
"""

from __future__ import annotations

import math

import numpy as np

from .bounds import tapered_geometric
from .uncertainty import ModalStd, modal_std_from_covariance

__all__ = ["ambient_mode_std", "neighbourhood_hz"]


def neighbourhood_hz(lam: complex, duration_s: float) -> float:
    """Half-width [Hz] of the bins around a pole (module docstring, step 1)."""
    f = lam.imag / (2 * math.pi)
    w = max(30 * abs(lam.real) / (2 * math.pi), 40.0 / duration_s)
    return float(min(w, 1.0, 0.4 * f))


def ambient_mode_std(y: np.ndarray, fs_hz: float, lam: complex, shape) -> ModalStd | None:
    """Std of a stationary mode's frequency and damping (module docstring); None if it cannot be computed.

    Parameters
    ----------
    y : ndarray (L, N)
        The zero-mean stationary record the mode was identified on (decimated).
    fs_hz : float
    lam : complex
        The identified pole [1/s] (Im > 0; a growing pole is taken with its mirror decay rate).
    shape : sequence of complex (L,)
        The identified mode shape.
    """
    y = np.atleast_2d(np.asarray(y, float))
    L, N = y.shape
    phi = np.asarray(shape, complex).ravel()
    if phi.size != L or not np.all(np.isfinite(phi)) or np.linalg.norm(phi) == 0:
        return None
    lam = complex(-max(abs(lam.real), 1e-6 * abs(lam)), abs(lam.imag))
    dt = 1.0 / fs_hz
    T = N * dt
    f0 = lam.imag / (2 * math.pi)
    W = neighbourhood_hz(lam, T)
    j = np.arange(1, N // 2)
    fj = j * fs_hz / N
    bins = j[np.abs(fj - f0) <= W]
    if bins.size < 8:
        return None
    z = (phi.conj() / np.linalg.norm(phi)) @ y
    pz = np.abs(np.fft.fft(z)[bins]) ** 2
    H, Hd = tapered_geometric(np.array([np.exp(lam * dt)]), N)
    h, hd = H[0, bins], Hd[0, bins]                      # at x = e^{-i w_j}
    ell = N * (1.0 + 2.0 * np.real(h))
    # step 2: q, n >= 0 by reweighted least squares
    A = np.column_stack([ell, np.full(bins.size, float(N))])
    w = np.full(bins.size, 1.0 / max(float(np.median(pz)), 1e-300))
    q = n = 0.0
    for _ in range(3):
        coef, *_ = np.linalg.lstsq(A * w[:, None], pz * w, rcond=None)
        q, n = max(float(coef[0]), 1e-300), max(float(coef[1]), 1e-12 * float(np.median(pz)) / N)
        E = q * ell + n * N
        w = 1.0 / E
    E = q * ell + n * N
    # step 3: Fisher information of (sigma, omega, q, n)
    dE = np.array([q * N * 2 * np.real(dt * hd), q * N * 2 * np.real(-1j * dt * hd), ell, np.full(bins.size, float(N))])
    F = (dE / E) @ (dE / E).T
    d = np.sqrt(np.maximum(np.diag(F), 1e-300))
    cov = np.linalg.pinv(F / np.outer(d, d), rcond=1e-12, hermitian=True) / np.outer(d, d)
    return modal_std_from_covariance([lam], cov[:2, :2])[0]
