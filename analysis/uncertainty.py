"""Uncertainty of identified modes: Cramer-Rao bound, least-squares covariance,
multi-window spread.

Cramer-Rao bound for damped sinusoids in white noise
----------------------------------------------------
Model, channel ``c`` of ``L``, ``K`` modes, sample times ``t_n``::

    y_c(t_n) = d_c + sum_k Re(a_ck exp(lambda_k t_n)) + e_c(n),   e_c ~ N(0, s_c^2) white

with ``lambda_k = sigma_k + i omega_k`` shared by all channels, complex
amplitudes ``a_ck = alpha_ck + i beta_ck`` and offsets ``d_c``. The Fisher
information is ``F = sum_c J_c^T J_c / s_c^2`` with the Jacobian columns::

    d y_c / d sigma_k = t Re(a_ck e^{lambda_k t})
    d y_c / d omega_k = -t Im(a_ck e^{lambda_k t})
    d y_c / d alpha_ck = Re(e^{lambda_k t}),   d y_c / d beta_ck = -Im(e^{lambda_k t})
    d y_c / d d_c = 1

and ``cov >= F^{-1}``. The bounds on ``f = omega / 2 pi`` and
``zeta = -sigma / |lambda|`` follow by the delta method with
``d zeta / d sigma = -omega^2 / |lambda|^3`` and
``d zeta / d omega = sigma omega / |lambda|^3``.

The same matrix, evaluated at the least-squares estimate with the residual
noise level, is the asymptotic covariance of the (maximum-likelihood) least-
squares fit of :mod:`whirlrig.analysis.refine`.

A record sampled at ``fs`` with one-sided white-noise PSD ``P`` has
``s^2 = P fs / 2``; the bound does not depend on ``fs`` once the modes are
resolved, so it may be evaluated on the decimated time grid with
``s^2 = P fs_dec / 2``.

References
----------
Yao, Y. and Pandit, S. M. (1995). Cramer-Rao lower bounds for a damped
sinusoidal process. IEEE Trans. Signal Processing 43(4), 878-885.
Kay, S. M. (1993). Fundamentals of Statistical Signal Processing: Estimation
Theory. Prentice Hall (Ch. 3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

__all__ = [
    "ModalStd",
    "fisher_damped_sinusoids",
    "modal_std_from_covariance",
    "crb_damped_sinusoids",
    "multi_window_std",
    "bootstrap",
]


@dataclass(frozen=True)
class ModalStd:
    """Standard deviations of one mode's parameters.

    Attributes
    ----------
    frequency_std_hz : float
        Std of the damped frequency ``Im(lambda) / 2 pi`` [Hz].
    damping_ratio_std : float
        Std of ``zeta`` [-].
    decay_rate_std_1_s : float
        Std of ``sigma = Re(lambda)`` [1/s].
    """

    frequency_std_hz: float
    damping_ratio_std: float
    decay_rate_std_1_s: float


def fisher_damped_sinusoids(t_s: np.ndarray, lambdas: Sequence[complex], amplitudes: np.ndarray,
                            noise_var: np.ndarray, *, offset: bool = True) -> np.ndarray:
    """Fisher information matrix of the damped-sinusoid model (module docstring).

    Parameters
    ----------
    t_s : ndarray (N,)
        Sample times [s] measured from the instant where ``amplitudes`` apply.
    lambdas : sequence of complex (K,)
        Poles [1/s].
    amplitudes : ndarray (K, L) complex
        Complex amplitude of each mode on each channel.
    noise_var : ndarray (L,)
        White-noise variance of each channel on this time grid.
    offset : bool
        Include a constant per channel as a nuisance parameter.

    Returns
    -------
    ndarray
        ``F`` with parameters ordered ``[sigma_1, omega_1, ..., sigma_K,
        omega_K, (alpha, beta per mode and channel), (d per channel)]``.
    """
    t = np.asarray(t_s, float)
    lam = np.asarray(lambdas, complex).ravel()
    amps = np.asarray(amplitudes, complex).reshape(lam.size, -1)
    var = np.broadcast_to(np.asarray(noise_var, float), (amps.shape[1],))
    K, L = amps.shape
    E = np.exp(np.outer(t, lam))  # (N, K)
    n_nl = 2 * K
    n_lin = 2 * K * L + (L if offset else 0)
    P = n_nl + n_lin
    F = np.zeros((P, P))
    for c in range(L):
        J = np.zeros((t.size, P))
        ae = E * amps[:, c][None, :]
        J[:, 0:n_nl:2] = t[:, None] * ae.real
        J[:, 1:n_nl:2] = -t[:, None] * ae.imag
        base = n_nl + 2 * K * c
        J[:, base:base + 2 * K:2] = E.real
        J[:, base + 1:base + 2 * K:2] = -E.imag
        if offset:
            J[:, n_nl + 2 * K * L + c] = 1.0
        F += J.T @ J / var[c]
    return F


def modal_std_from_covariance(lambdas: Sequence[complex], cov_nl: np.ndarray) -> list[ModalStd]:
    """Frequency, damping-ratio and decay-rate std of each mode from the ``(2K, 2K)``
    covariance of ``[sigma_1, omega_1, ...]`` (delta method)."""
    out = []
    for k, lam in enumerate(np.asarray(lambdas, complex).ravel()):
        s, w = lam.real, lam.imag
        r3 = abs(lam) ** 3
        g = np.array([-w * w / r3, s * w / r3])
        C = cov_nl[2 * k:2 * k + 2, 2 * k:2 * k + 2]
        var_z = float(g @ C @ g)
        out.append(ModalStd(
            frequency_std_hz=float(math.sqrt(max(C[1, 1], 0.0)) / (2 * math.pi)),
            damping_ratio_std=float(math.sqrt(max(var_z, 0.0))),
            decay_rate_std_1_s=float(math.sqrt(max(C[0, 0], 0.0))),
        ))
    return out


def crb_damped_sinusoids(t_s: np.ndarray, lambdas: Sequence[complex], amplitudes: np.ndarray,
                         noise_std: float | Sequence[float], *, offset: bool = True) -> list[ModalStd]:
    """Cramer-Rao bound of frequency and damping ratio of K damped sinusoids on L channels.

    Parameters
    ----------
    t_s : ndarray (N,)
        Sample times [s] from the instant the amplitudes refer to.
    lambdas : sequence of complex
        True poles [1/s].
    amplitudes : ndarray (K, L) complex
        True complex amplitudes (signal unit).
    noise_std : float or sequence of float
        White-noise std per channel on this grid (signal unit).
    offset : bool
        Count an unknown constant offset per channel.

    Returns
    -------
    list of ModalStd
        The square roots of the bound for each mode.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(15000) / 500.0
    >>> lam = [complex(-0.113, 2 * np.pi * 1.8)]
    >>> crb = crb_damped_sinusoids(t, lam, np.array([[1.0, -1j]]), 0.07)
    >>> crb[0].damping_ratio_std < 1e-4
    True
    """
    lam = np.asarray(lambdas, complex).ravel()
    amps = np.asarray(amplitudes, complex).reshape(lam.size, -1)
    std = np.broadcast_to(np.asarray(noise_std, float), (amps.shape[1],))
    if np.any(std <= 0):
        raise ValueError(f"noise_std must be positive, got {noise_std!r}")
    F = fisher_damped_sinusoids(t_s, lam, amps, std**2, offset=offset)
    cov = np.linalg.pinv(F)  # pinv: an unused channel (zero amplitude) leaves F singular in its block
    return modal_std_from_covariance(lam, cov[: 2 * lam.size, : 2 * lam.size])


def multi_window_std(full: Sequence[tuple[float, float]], windows: Sequence[Sequence[tuple[float, float]]],
                     *, tol_frequency: float = 0.05) -> list[tuple[float, float, int]]:
    """Std of full-record estimates from the spread over ``K`` shorter windows.

    Each full-record mode ``(f, zeta)`` is matched in each window's list to the
    nearest frequency within ``tol_frequency`` (relative). With ``n`` matches the
    std of the full-record estimate is taken as ``std(window estimates) /
    sqrt(n)`` (the full record holds the ``n`` windows' information; for
    ambient data the variance of damping estimates scales as 1 / duration).

    Returns
    -------
    list of (frequency_std_hz, damping_ratio_std, n_windows_matched); nan
    where fewer than two windows matched.
    """
    out = []
    for f, _z in full:
        fs_, zs_ = [], []
        for wl in windows:
            if not wl:
                continue
            cand = min(wl, key=lambda m: abs(m[0] - f))
            if abs(cand[0] - f) <= tol_frequency * f:
                fs_.append(cand[0])
                zs_.append(cand[1])
        n = len(fs_)
        if n < 2:
            out.append((float("nan"), float("nan"), n))
        else:
            out.append((float(np.std(fs_, ddof=1) / math.sqrt(n)), float(np.std(zs_, ddof=1) / math.sqrt(n)), n))
    return out


def bootstrap(fn: Callable[[np.random.Generator], object], n: int, seed: int = 0) -> list:
    """Run ``fn(rng)`` ``n`` times with independent generators from one seed (deterministic)."""
    ss = np.random.SeedSequence(seed)
    return [fn(np.random.default_rng(s)) for s in ss.spawn(n)]
