"""Least-squares (maximum-likelihood) refinement of free-decay poles.

ERA gives the poles in one SVD, close to but not at the Cramer-Rao bound. In
white noise the maximum-likelihood estimate of the poles is the nonlinear
least-squares fit of the damped-sinusoid model (see
:mod:`whirlrig.analysis.uncertainty`) to the record. The amplitudes and offsets
enter linearly, so they are eliminated (variable projection, Golub & Pereyra
1973): only ``2 K`` parameters ``(sigma_k, omega_k)`` are iterated, started from
the ERA poles.

References
----------
Golub, G. H. and Pereyra, V. (1973). The differentiation of pseudo-inverses
and nonlinear least squares problems whose variables separate. SIAM J. Numer.
Anal. 10(2), 413-432.
Kay, S. M. (1993). Fundamentals of Statistical Signal Processing: Estimation
Theory, Ch. 7 (MLE in white Gaussian noise is least squares).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import optimize as _opt
from scipy import signal as _sig

from .uncertainty import fisher_damped_sinusoids, modal_std_from_covariance, n_poly, poly_columns

__all__ = ["SinusoidFit", "basis", "fit_damped_sinusoids", "fixed_pole_amplitudes"]


@dataclass(frozen=True, eq=False)
class SinusoidFit:
    """Result of :func:`fit_damped_sinusoids`.

    Attributes
    ----------
    lambdas : ndarray (K,) complex
        Poles [1/s].
    amplitudes : ndarray (K, L) complex
        Complex amplitude of each mode on each channel at the first sample.
    offsets : ndarray (L,) or (L, k)
        Constant per channel, or the Legendre coefficients of its drift (``offset`` = k > 1).
    noise_var : ndarray (L,)
        White-equivalent residual variance per channel on the fit grid
        (from the residual PSD in ``band_hz``).
    std : list of ModalStd
        Asymptotic std of each mode (inverse Fisher information at the fit).
    energy_snr : ndarray (K,)
        ``sum_t |mode k|^2 / noise_var`` summed over channels: the detection
        statistic of each mode (about ``2 L`` for a mode that is only noise,
        more after the optimiser picks the best noise feature).
    rss : float
        Residual sum of squares.
    success : bool
    nfev : int
    """

    lambdas: np.ndarray
    amplitudes: np.ndarray
    offsets: np.ndarray
    noise_var: np.ndarray
    std: list
    energy_snr: np.ndarray
    rss: float
    success: bool
    nfev: int


def basis(t: np.ndarray, lambdas: np.ndarray, offset=True, drift: np.ndarray | None = None) -> np.ndarray:
    """Columns ``Re e^{lambda t}, -Im e^{lambda t}`` per mode, then the polynomial nuisance terms
    (``offset``: :func:`~whirlrig.analysis.uncertainty.n_poly`; True is a constant; ``drift``: those
    columns already computed)."""
    E = np.exp(np.outer(t, lambdas))
    kp = n_poly(offset)
    B = np.empty((t.size, 2 * lambdas.size + kp))
    B[:, 0:2 * lambdas.size:2] = E.real
    B[:, 1:2 * lambdas.size:2] = -E.imag
    if kp:
        B[:, 2 * lambdas.size:] = poly_columns(t, kp) if drift is None else drift
    return B


def fixed_pole_amplitudes(t: np.ndarray, y: np.ndarray, lambdas: np.ndarray, offset=True
                          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Least squares of ``y`` (channels, N) on :func:`basis` with the poles fixed, its columns scaled
    to unit norm (a pole growing fast over a long window, e^30, would otherwise swamp the others'
    columns and their amplitudes fall below the solver's cut-off); ``(amplitudes (K, channels)
    complex, coefficients, basis)``."""
    B = basis(t, lambdas, offset)
    norms = np.maximum(np.linalg.norm(B, axis=0), 1e-300)
    coef = np.linalg.lstsq(B / norms, y.T, rcond=None)[0] / norms[:, None]
    K = lambdas.size
    return coef[0:2 * K:2] + 1j * coef[1:2 * K:2], coef, B


def _unpack(p):
    return p[0::2] + 1j * p[1::2]


def fit_damped_sinusoids(t_s: np.ndarray, y: np.ndarray, lambdas0, *, offset=True,
                         band_hz: tuple[float, float] | None = None, max_nfev: int = 200) -> SinusoidFit:
    """Variable-projection least-squares fit of K damped sinusoids to L channels.

    Parameters
    ----------
    t_s : ndarray (N,)
        Sample times [s]; amplitudes refer to ``t_s[0]``.
    y : ndarray (L, N)
        Signals (band-limited free decay).
    lambdas0 : sequence of complex
        Starting poles [1/s] (e.g. ERA's), positive imaginary parts.
    offset : bool or int
        Fit a constant per channel (True), or a drift: ``k`` Legendre polynomials over the window.
    band_hz : (float, float), optional
        Band over which the residual PSD sets the white-equivalent noise
        variance (default: the band spanned by the poles, +-50 %).
    max_nfev : int
        Cap on residual evaluations.

    Returns
    -------
    SinusoidFit
    """
    t = np.asarray(t_s, float) - float(t_s[0])
    y = np.atleast_2d(np.asarray(y, float))
    L, N = y.shape
    lam0 = np.asarray(lambdas0, complex).ravel()
    K = lam0.size
    if K == 0:
        raise ValueError("fit_damped_sinusoids needs at least one starting pole")
    fs = 1.0 / float(np.median(np.diff(t)))
    p0 = np.empty(2 * K)
    p0[0::2] = lam0.real
    p0[1::2] = lam0.imag
    # keep every pole oscillatory and below Nyquist; sigma within -fs/4 .. 10 / T 1/s (no growth
    # beyond e^10 over the window: a physical response does not, and the basis stays conditioned)
    T = float(t[-1] - t[0]) if t.size > 1 else 1.0
    lo = np.empty(2 * K)
    hi = np.empty(2 * K)
    lo[0::2], hi[0::2] = -fs / 4, min(fs / 4, 10.0 / T)
    lo[1::2], hi[1::2] = 1e-3, np.pi * fs * 0.98
    p0 = np.clip(p0, lo + 1e-9, hi - 1e-9)
    Yt = y.T  # (N, L)

    cache: dict = {}
    drift = poly_columns(t, n_poly(offset))

    def projected(p):
        key = p.tobytes()
        if key not in cache:
            cache.clear()
            lam_ = _unpack(p)
            Q, R = np.linalg.qr(basis(t, lam_, offset, drift))
            coef = np.linalg.lstsq(R, Q.T @ Yt, rcond=None)[0]
            cache[key] = (lam_, Q, coef, Yt - Q @ (Q.T @ Yt))
        return cache[key]

    def resid(p):
        return projected(p)[3].ravel()

    def jac(p):
        # variable projection, Kaufman's form: J = -(I - P) dB/dtheta c; for mode k,
        # d/dsigma Re(a e^{lambda t}) = t Re(a e^{lambda t}), d/domega = -t Im(a e^{lambda t})
        lam_, Q, coef, _r = projected(p)
        a = coef[0:2 * K:2] + 1j * coef[1:2 * K:2]                      # (K, L)
        d = (t[:, None] * np.exp(np.outer(t, lam_)))[:, None, :] * a.T[None, :, :]     # (N, L, K)
        V = np.empty((N, L, 2 * K))
        V[:, :, 0::2], V[:, :, 1::2] = d.real, -d.imag
        V = V.reshape(N, L * 2 * K)
        J = -(V - Q @ (Q.T @ V))
        return J.reshape(N, L, 2 * K).reshape(N * L, 2 * K)

    sol = _opt.least_squares(resid, p0, jac=jac, bounds=(lo, hi), x_scale="jac", method="trf",
                             max_nfev=max_nfev, xtol=1e-10, ftol=1e-12)
    lam = _unpack(sol.x)
    B = basis(t, lam, offset)
    coef, *_ = np.linalg.lstsq(B, Yt, rcond=None)
    r = Yt - B @ coef
    amps = (coef[0:2 * K:2] + 1j * coef[1:2 * K:2])  # (K, L): Re(a e^{lt}) = alpha Re - beta Im
    kp = n_poly(offset)
    offs = (coef[2 * K:].T if kp > 1 else coef[-1]) if kp else np.zeros(L)
    # white-equivalent noise variance from the residual PSD over the modal band
    if band_hz is None:
        f = lam.imag / (2 * np.pi)
        band_hz = (0.5 * f.min(), min(1.5 * f.max(), 0.45 * fs))
    nper = int(min(N, max(64, 4 * fs / max(band_hz[0], 0.1))))
    fr, P = _sig.welch(r.T, fs=fs, nperseg=nper, axis=-1)
    sel = (fr >= band_hz[0]) & (fr <= band_hz[1])
    if np.count_nonzero(sel) >= 3:
        noise_var = np.median(P[:, sel], axis=1) * fs / 2
    else:
        noise_var = r.var(axis=0)
    noise_var = np.maximum(noise_var, 1e-300)
    F = fisher_damped_sinusoids(t, lam, amps, noise_var, offset=offset)
    cov = np.linalg.pinv(F)[: 2 * K, : 2 * K]
    std = modal_std_from_covariance(lam, cov)
    E = np.exp(np.outer(t, lam))
    energy = np.array([sum(np.sum(np.real(amps[k, c] * E[:, k]) ** 2) / noise_var[c] for c in range(L))
                       for k in range(K)])
    return SinusoidFit(lam, amps, np.asarray(offs), noise_var, std, energy, float(np.sum(r**2)),
                       bool(sol.success), int(sol.nfev))
