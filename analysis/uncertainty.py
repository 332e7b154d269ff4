"""Uncertainty of identified modes: Cramer-Rao bound, least-squares covariance,
its forced-decay (coloured residual) form, multi-window spread.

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

Free decay with a forced (coloured) residual
--------------------------------------------
In the tunnel the tap response rides on the response of the same modes to
the turbulence. By linearity the record is the deterministic decay of the
tap's initial state plus the *stationary* forced response plus the
measurement noise, so the least-squares fit still estimates the decay, but
its error is no longer white: most of it is the forced response, a
narrow-band process at the very frequencies and bandwidths of the modes. The
white-noise Fisher information then overstates the precision many times (on
the simulated rig the damping errors were 2-19 of its standard deviations).
:func:`forced_decay_std` gives the honest covariance of the same fit in four
steps:

1. Noise model. The forced response of mode ``k`` is a circular complex
   Ornstein-Uhlenbeck process in the mode's coordinate (the modal coordinate
   of a lightly damped mode driven by broadband forcing): on the channels its
   covariance is ``q_k R_k``, ``R_k[(c, t), (d, s)] = 1/2 Re(a_ck conj(a_dk)
   exp(lambda_k (t - s)))`` for ``t >= s`` (transposed for ``t < s``), with
   the unit mode shape ``a_k`` of the fit (a tap excites the mode in its own
   shape; the decay rate floored at ``1 / T``). The white floor ``W =
   diag(s_c^2)`` is the fit's white-equivalent in-band level. Only the ``K``
   levels ``q_k >= 0`` are unknown.
2. Levels. The fit removes from the residual the part of the noise along its
   own Jacobian ``J`` (``r = (I - P) e``, ``P`` the projector on the columns
   of ``J``), and for a lightly damped mode on a record of a few of its time
   constants that is most of the forced response near the peak. The levels
   are therefore fitted, by the Whittle (periodogram) likelihood, to the
   residual's modal periodograms ``|a_k^H r(f)|^2`` over ``+-band_halfwidth``
   bins or half-power bandwidths around each mode, against their exact
   expectation ``u^H (W + sum_l q_l R_l) u`` with ``u = (I - P) a_k e^{i 2
   pi f t}`` (the projection accounted for), by iteratively reweighted
   non-negative least squares. The Lorentzian skirts of a strongly forced
   mode carry most of this information: weighting by the model (Whittle)
   rather than by the kernel alone (a MINQUE quadratic form ``r^T R_k r``)
   took 16 synthetic records forced at 1/10 of the tap response from a
   normalised damping error rms of 1.33 (worst 4.3) to 0.85 (worst 2.2).
3. Whiteness test. ``2 (nll(0) - nll(q))`` is the likelihood-ratio statistic
   of "no forced part"; the residual is called coloured when it exceeds the
   ``1 - alpha`` quantile of ``chi2(K)`` (with ``q >= 0`` the null law is a
   mixture of ``chi2(0..K)``, so this would be conservative with the true
   floor; the fit's floor, a Welch median, runs about 5 % low and makes the
   statistic more liberal: with ``alpha = 1e-3`` the measured false-alarm rate
   on 600 white-noise two-mode decays is 0.5 %, and a false alarm costs
   little, the forced std then being close to the white one). A portmanteau
   test (Ljung-Box) on the decimated residual would not do: the anti-alias
   low-pass makes even white measurement noise correlated from one decimated
   sample to the next (lag-1 correlation 0.3 after
   :func:`~whirlrig.analysis.preprocess.lowpass_decimate`; Ljung-Box(20) of
   900 such samples of white noise is about 150 against a 1 % critical value
   of 38).
4. Covariance. The fit is an ordinary (unweighted) least-squares fit, so its
   covariance is the sandwich ``H^-1 J^T (W + sum_k q_k R_k) J H^-1`` with
   ``H = J^T J``; the bounds on ``f`` and ``zeta`` follow by the delta method
   as above.

Why not a data-driven spread of the residual: at the least-squares optimum
``J^T r = 0``, the residual holds nothing of the noise along the directions
that move the estimates, so a (block) bootstrap of the residual or a HAC
(Newey-West) estimate of ``J^T R J`` from it is biased low exactly where it
matters (for a 0.7 % mode on a 30 s window the projection removes 80-90 %
of the forced response near the peak); several windows of one decay are not
alike (the amplitude falls) and give a spread with one or two degrees of
freedom. The parametric model needs only ``K`` levels and accounts for the
projection.

This is first order: it leaves out the second-order bias of a strongly
forced fit (on the synthetic records with the forced response at 1/5-1/20 of
the tap response the mean normalised damping error is -0.1 to -0.6: the
forced energy makes the decay look slightly slower) and the cross-correlation
of the forced responses of two modes (small for modes further apart than
their bandwidths). Measured (``tests/analysis/test_uncertainty_forced.py``):
on exact Ornstein-Uhlenbeck forcing the std is the Monte-Carlo scatter of the
fit within 15 % and the levels are median-unbiased; through
:func:`~whirlrig.analysis.identify.identify` the normalised damping error rms
of synthetic forced decays went from 30-40 (white std) to 1.1-1.2.

References
----------
Yao, Y. and Pandit, S. M. (1995). Cramer-Rao lower bounds for a damped
sinusoidal process. IEEE Trans. Signal Processing 43(4), 878-885.
Kay, S. M. (1993). Fundamentals of Statistical Signal Processing: Estimation
Theory. Prentice Hall (Ch. 3).
White, H. (1980). A heteroskedasticity-consistent covariance matrix estimator
and a direct test for heteroskedasticity. Econometrica 48(4), 817-838 (the
sandwich covariance of a least-squares fit under a misspecified noise).
Whittle, P. (1953). Estimation and information in stationary time series.
Arkiv for Matematik 2(5), 423-434.
Brincker, R. and Ventura, C. (2015). Introduction to Operational Modal
Analysis. Wiley (the modal coordinates of a forced response).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
from scipy import optimize as _opt
from scipy import signal as _sig
from scipy import stats as _stats

__all__ = [
    "ModalStd",
    "fisher_damped_sinusoids",
    "modal_std_from_covariance",
    "crb_damped_sinusoids",
    "ForcedDecayStd",
    "forced_decay_std",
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


def n_poly(offset) -> int:
    """Number of drift terms per channel: ``True`` one (a constant), ``False`` none, an integer
    ``k`` the cosines of :func:`poly_columns` (a slow drift)."""
    return int(offset) if not isinstance(offset, (bool, np.bool_)) else (1 if offset else 0)


def poly_columns(t: np.ndarray, k: int) -> np.ndarray:
    """``(N, k)`` drift basis over the window: ``cos(pi j (t - t_0) / T)``, ``j = 0 .. k-1`` (a
    constant first; the cosine transform's basis spans the smooth signals slower than
    ``(k - 1) / 2T`` Hz without the end effects of polynomials)."""
    t = np.asarray(t, float)
    if k <= 0:
        return np.zeros((t.size, 0))
    span = float(t[-1] - t[0]) if t.size > 1 else 1.0
    x = (t - t[0]) / (span if span > 0 else 1.0)
    return np.cos(np.pi * np.outer(x, np.arange(k)))


def _jacobian(t: np.ndarray, lam: np.ndarray, amps: np.ndarray, offset) -> np.ndarray:
    """Jacobian of the damped-sinusoid model, ``(L, N, P)``, parameters ordered as in
    :func:`fisher_damped_sinusoids` (module docstring for the columns); ``offset``: :func:`n_poly`."""
    K, L = amps.shape
    E = np.exp(np.outer(t, lam))  # (N, K)
    n_nl = 2 * K
    kp = n_poly(offset)
    Pc = poly_columns(t, kp)
    P = n_nl + 2 * K * L + L * kp
    J = np.zeros((L, t.size, P))
    for c in range(L):
        ae = E * amps[:, c][None, :]
        J[c, :, 0:n_nl:2] = t[:, None] * ae.real
        J[c, :, 1:n_nl:2] = -t[:, None] * ae.imag
        base = n_nl + 2 * K * c
        J[c, :, base:base + 2 * K:2] = E.real
        J[c, :, base + 1:base + 2 * K:2] = -E.imag
        if kp:
            J[c, :, n_nl + 2 * K * L + c * kp:n_nl + 2 * K * L + (c + 1) * kp] = Pc
    return J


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
    J = _jacobian(t, lam, amps, offset)
    F = np.zeros((J.shape[2], J.shape[2]))
    for c in range(J.shape[0]):
        F += J[c].T @ J[c] / var[c]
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


class _ModalCovariance:
    """Covariance operator ``R`` of the stationary forced response of one mode (unit modal variance).

    ``R[(c, t), (d, s)] = 1/2 Re(a_c conj(a_d) z^(t - s))`` for ``t >= s`` and
    the transpose for ``t < s``, ``z = exp(lambda dt)`` (module docstring).
    Applied to a signal by causal and anti-causal first-order recursions on
    the modal combinations ``conj(a) . x`` and ``a . x``, in ``O(N)``, never as
    an ``N L x N L`` matrix.
    """

    def __init__(self, lam: complex, shape: np.ndarray, dt: float, min_decay_rate_1_s: float):
        a = np.asarray(shape, complex)
        norm = float(np.linalg.norm(a))
        self.a = a / norm if norm > 0 else np.full(a.shape, 1.0 / math.sqrt(a.size), complex)
        # a stationary response needs a decaying kernel: a (spurious) growing pole gets the mirror
        # decay rate, and no kernel decays slower than the record is long
        sigma = -max(abs(lam.real), min_decay_rate_1_s)
        self.z = complex(np.exp(complex(sigma, lam.imag) * dt))

    def apply(self, x: np.ndarray) -> np.ndarray:
        """``R x`` for a real or complex ``(L, N, m)`` array.

        With ``1/2 Re(w) = (w + conj(w)) / 4``:
        ``(R x)_c(t) = 1/4 [a_c C_z(conj(a).x) + conj(a_c) C_conj(z)(a.x)
        + conj(a_c) A_z(a.x) + a_c A_conj(z)(conj(a).x)]`` with ``C`` the causal
        sum over ``s <= t`` and ``A`` the anti-causal sum over ``s > t`` of
        ``z^|t - s|`` times the argument.
        """
        a = self.a
        Xc = np.tensordot(a.conj(), x, axes=(0, 0))  # conj(a) . x, (N, m)
        z, zc = self.z, self.z.conjugate()
        g1 = _sig.lfilter([1.0], [1.0, -z], Xc, axis=0) + _sig.lfilter([0.0, zc], [1.0, -zc], Xc[::-1], axis=0)[::-1]
        if np.isrealobj(x):   # then a . x = conj(conj(a) . x), so g2 = conj(g1): half the recursions
            return 0.5 * np.real(np.multiply.outer(a, g1))
        Xa = np.tensordot(a, x, axes=(0, 0))  # a . x
        g2 = _sig.lfilter([1.0], [1.0, -zc], Xa, axis=0) + _sig.lfilter([0.0, z], [1.0, -z], Xa[::-1], axis=0)[::-1]
        return 0.25 * (np.multiply.outer(a, g1) + np.multiply.outer(a.conj(), g2))


@dataclass(frozen=True)
class ForcedDecayStd:
    """Result of :func:`forced_decay_std`.

    Attributes
    ----------
    std : tuple of ModalStd
        Std of each mode from the sandwich covariance with the fitted forced
        levels (equal to the white-floor sandwich where a level is 0).
    forced_variance : tuple of float
        ``q_k``: variance of each mode's forced response in its unit shape
        [signal unit^2] (0: none detected).
    forced_to_white : tuple of float
        Peak of each mode's forced spectrum over the white floor in the same
        modal periodogram (a size of the colouring; 0 without a forced part).
    lr_statistic : float
        Whittle likelihood-ratio statistic of "no forced part".
    lr_threshold : float
        Its ``1 - alpha`` critical value (``chi2(K)`` quantile).
    coloured : bool
        ``lr_statistic > lr_threshold``: the residual is not white in the band.
    n_bins : int
        Periodogram ordinates used for the levels.
    """

    std: tuple
    forced_variance: tuple
    forced_to_white: tuple
    lr_statistic: float
    lr_threshold: float
    coloured: bool
    n_bins: int


def _whittle_nll(pgram: np.ndarray, expected: np.ndarray) -> float:
    """Whittle negative log-likelihood of periodogram ordinates (exponential with the expected mean)."""
    e = np.maximum(expected, 1e-300)
    return float(np.sum(np.log(e) + pgram / e))


def forced_decay_std(t_s: np.ndarray, y: np.ndarray, lambdas: Sequence[complex], amplitudes: np.ndarray,
                     offsets: np.ndarray | None, noise_var: Sequence[float], *, band_halfwidth: float = 10.0,
                     alpha: float = 1e-3, max_iter: int = 40) -> ForcedDecayStd:
    """Covariance of a free-decay least-squares fit when the decay is also forced (module docstring).

    Parameters
    ----------
    t_s : ndarray (N,)
        Uniform sample times of the fit [s]; the amplitudes refer to ``t_s[0]``.
    y : ndarray (L, N)
        The record the fit was made on (signal unit).
    lambdas : sequence of complex (K,)
        Fitted poles [1/s].
    amplitudes : ndarray (K, L) complex
        Fitted complex amplitudes (``y_c ~ d_c + sum_k Re(a_ck e^{lambda_k (t - t_0)})``).
    offsets : ndarray (L,) or (L, k), or None
        Fitted constants, or Legendre coefficients of a fitted drift (None: the model has no offset).
    noise_var : sequence of float (L,)
        White-equivalent in-band noise variance per channel on this grid (the
        fit's ``noise_var``) [signal unit^2].
    band_halfwidth : float
        Half-width of the periodogram band of each mode, in frequency bins
        ``1 / T`` or half-power bandwidths ``|sigma| / 2 pi``, whichever is wider.
    alpha : float
        False-alarm probability of the whiteness test.
    max_iter : int
        Iterations of the reweighted least squares for the levels.

    Returns
    -------
    ForcedDecayStd

    Examples
    --------
    A white-noise free decay: no forced part is found, the std is the white one.

    >>> import numpy as np
    >>> t = np.arange(750) / 25.0
    >>> lam = [complex(-0.12, 2 * np.pi * 2.0)]
    >>> amps = np.array([[1.0, -1.0j]])
    >>> rng = np.random.default_rng(0)
    >>> y = np.real(amps.T * np.exp(lam[0] * t)) + 0.05 * rng.standard_normal((2, t.size))
    >>> res = forced_decay_std(t, y, lam, amps, np.zeros(2), [0.0025, 0.0025])
    >>> bool(res.coloured)
    False
    """
    t = np.asarray(t_s, float)
    y = np.atleast_2d(np.asarray(y, float))
    lam = np.asarray(lambdas, complex).ravel()
    L, N = y.shape
    K = lam.size
    if t.ndim != 1 or t.size != N or N < 16:
        raise ValueError(f"t_s must be 1-D with one time per sample of y ({N}, at least 16), got shape {t.shape}")
    if K == 0:
        raise ValueError("forced_decay_std needs at least one pole")
    amps = np.asarray(amplitudes, complex).reshape(K, -1)
    if amps.shape[1] != L:
        raise ValueError(f"amplitudes must be (K, L) = ({K}, {L}), got {np.shape(amplitudes)}")
    wv = np.broadcast_to(np.asarray(noise_var, float), (L,)).copy()
    if not np.all(np.isfinite(wv)) or np.any(wv <= 0):
        raise ValueError(f"noise_var must be positive and finite, got {noise_var!r}")
    if not (0 < alpha < 1):
        raise ValueError(f"alpha must be in (0, 1), got {alpha!r}")
    if not (band_halfwidth > 0):
        raise ValueError(f"band_halfwidth must be positive, got {band_halfwidth!r}")
    offset = 0
    tt = t - t[0]
    dt = float(np.median(np.diff(tt)))
    T = N * dt
    E = np.exp(np.outer(tt, lam))  # (N, K)
    r = y - np.real(amps.T @ E.T)
    if offsets is not None:     # constants (L,) or Legendre coefficients (L, k) of a drift
        c = np.asarray(offsets, float).reshape(L, -1)
        offset = c.shape[1]
        r = r - c @ poly_columns(tt, offset).T

    # the fit's Jacobian, its normal matrix and an orthonormal basis of its columns (projector P)
    J = _jacobian(tt, lam, amps, offset)
    Jf = J.reshape(L * N, -1)
    H = Jf.T @ Jf
    U, sv, _ = np.linalg.svd(Jf, full_matrices=False)
    Q = U[:, sv > sv[0] * 1e-10].reshape(L, N, -1)
    # the residual of the linearised fit: at a least-squares optimum (J^T r = 0) this changes
    # nothing; at poles from another estimator (log decrement) it removes their first-order misfit,
    # which would otherwise look like a forced part at the modes
    Qf = Q.reshape(L * N, -1)
    r = (r.ravel() - Qf @ (Qf.T @ r.ravel())).reshape(L, N)
    kernels = [_ModalCovariance(lam[k], amps[k], dt, 1.0 / T) for k in range(K)]

    # step 2: modal periodograms of the residual against their expectation, level by level
    df = 1.0 / T
    pgrams, A_all, W_all, peak = [], [], [], []
    for k in range(K):
        fk = lam[k].imag / (2 * np.pi)
        h = min(max(band_halfwidth * df, band_halfwidth * abs(lam[k].real) / (2 * np.pi)), 0.5 * abs(fk))
        j = np.arange(max(int(np.ceil((fk - h) / df)), 1), min(int(np.floor((fk + h) / df)), (N - 1) // 2) + 1)
        if j.size > 32:  # a subset of the (independent) ordinates is enough for K levels
            j = j[:: int(np.ceil(j.size / 32))]
        if j.size == 0:
            continue
        f = j * df
        v = kernels[k].a[:, None, None] * np.exp(2j * np.pi * f[None, None, :] * tt[None, :, None])  # (L, N, m)
        vf = v.reshape(L * N, -1)
        pgrams.append(np.abs(r.ravel() @ vf.conj()) ** 2)
        u = (vf - Qf @ (Qf.T @ vf)).reshape(L, N, -1)
        A_all.append(np.array([np.sum((u.conj() * kl.apply(u)).real, axis=(0, 1)) for kl in kernels]))
        W_all.append(np.tensordot(wv, np.sum(np.abs(u) ** 2, axis=1), axes=(0, 0)))
        peak.append((k, int(np.argmin(np.abs(f - fk)))))
    if not pgrams:
        nb = 0
        q = np.zeros(K)
        lr = 0.0
    else:
        pg = np.concatenate(pgrams)
        A = np.concatenate(A_all, axis=1)  # (K, M): expectation per unit level
        Wf = np.concatenate(W_all)  # expectation of the white floor
        nb = pg.size
        # Whittle likelihood by iteratively reweighted NNLS: at the fixed point its score
        # sum (I - E) / E^2 dE/dq vanishes, i.e. the maximum-likelihood levels
        q = np.zeros(K)
        Ef = Wf.copy()
        for _ in range(max_iter):
            w = 1.0 / np.maximum(Ef, 1e-300)
            q_new, _res = _opt.nnls(A.T * w[:, None], (pg - Wf) * w)
            done = np.allclose(q_new, q, rtol=1e-4, atol=1e-12 * max(float(np.max(q_new)), 1e-300))
            q = q_new
            Ef = Wf + A.T @ q
            if done:
                break
        # step 3: likelihood ratio of "no forced part"
        lr = max(2.0 * (_whittle_nll(pg, Wf) - _whittle_nll(pg, Ef)), 0.0)
    threshold = float(_stats.chi2.ppf(1.0 - alpha, K))
    ratio = [0.0] * K
    if pgrams:
        off = 0
        for (k, i0), pk in zip(peak, pgrams):
            col = off + i0
            ratio[k] = float(A[k, col] * q[k] / max(Wf[col], 1e-300))
            off += pk.size

    # step 4: sandwich covariance of the least-squares fit
    meat = sum(wv[c] * (J[c].T @ J[c]) for c in range(L))
    for k in range(K):
        if q[k] > 0:
            meat = meat + q[k] * (Jf.T @ kernels[k].apply(J).reshape(L * N, -1))
    Hi = np.linalg.pinv(H)
    cov = Hi @ meat @ Hi
    std = modal_std_from_covariance(lam, cov[: 2 * K, : 2 * K])
    return ForcedDecayStd(tuple(std), tuple(float(x) for x in q), tuple(ratio), float(lr), threshold,
                          bool(lr > threshold), int(nb))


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
