"""Ambient modes from their spectral peak: the Whittle fit of the neighbourhood and its std.

For a mode identified in a stationary (turbulence-driven) record, the information about its
decay rate and frequency is in the shape of its spectral peak. Along the mode's shape ``phi`` the
record is a scalar complex process ``z_n = phi^H y_n / |phi|`` whose expected DFT ordinates near
the peak are, exactly for a finite record of ``N`` samples (:mod:`whirlrig.analysis.bounds`),

    E |Z_j|^2 = N (n0 + n1 (f_j - f0)) + N (q + 2 Re((q - i p) h(rho e^{-i w_j}))),
    h(x) = sum_{m=1}^{N-1} (1 - m / N) x^m,   rho = e^{lambda dt},

the modal coordinate an Ornstein-Uhlenbeck process of variance ``q`` (the mode driven by
broadband turbulence) over a locally linear background (measurement noise, the feed-through of
an accelerometer, the skirts of other modes). ``p`` is the dispersive part of the peak: the
mode's response correlates with what else the forcing drives at that frequency (the conjugate
poles, the feed-through), which makes a peak asymmetric; without it the damping of a strongly
damped mode comes out low. :func:`fit_ambient_mode`:

1. the periodogram of ``z`` over the bins within ``W`` of the peak, ``W`` = 30 half-power
   bandwidths or 40 bins, at most 1 Hz and 40 % of the frequency (of the starting pole; when the
   fitted peak turns out wider than that, once more on the fitted pole's neighbourhood);
2. ``q``, ``p``, ``n0``, ``n1`` by a reweighted least-squares fit with the starting pole fixed
   (the model is linear in them);
3. Fisher scoring of the Whittle likelihood ``sum_j log E_j + |Z_j|^2 / E_j`` in all six
   parameters (periodogram ordinates exponential with mean ``E_j``), halving a step that does not
   improve it, the decay rate kept negative (a stationary model);
4. the std from the inverse Fisher information ``F_ab = sum_j dE_j/da dE_j/db / E_j^2`` at the
   estimate; frequency and damping ratio by the delta method;
5. on the record around a tap with the tap's fitted response subtracted (``tap_window``), the
   first-order bias of the change that subtraction makes to the expected periodogram taken off the
   pole (:func:`state_removal_bias`).

Modes sharing a neighbourhood (``others``): each further pole adds its own OU term
``q_k + 2 Re((q_k - i p_k) h_k)`` with its own four parameters, all fitted together and the std of
the mode from the joint Fisher information; the peak ratio counts the other modes' peaks as
background, and :attr:`AmbientFit.likelihood_ratio` is twice the log-likelihood the mode's pole
gains on its bins (the other poles held).

Coloured forcing (decision): a forcing spectrum ``S(f)`` that varies across the neighbourhood
makes the peak ``|H|^2 S``. Its partial fractions are the mode's pole term with the complex
residue ``S(lambda)`` - exactly the OU term with ``q`` and the dispersive ``p`` - plus terms at
the forcing's own poles, smooth near the mode. A slope ``exp(a df)`` of ``S`` multiplying the
peak is, to first order, ``df`` times the Lorentzian, which is the dispersive shape of ``p``; a
curvature ``b df^2`` is a constant plus a multiple of the Lorentzian (``n0`` and ``q``). Fitted
as extra parameters both were nearly degenerate with ``p``, ``q``, ``n0`` (on the 10
coloured-forcing records of DEV the Fisher matrix was near singular and the scoring stalled at its
start); a quadratic, log-linear or log-quadratic background instead gained nothing on 27
coloured-forcing records of DEV2/DEV3 (damping error over bound rms 1.79 with the linear one,
1.83-1.88 with those), so the model keeps ``q``, ``p`` and the linear background. What biased ambient modes under coloured
forcing on the development records was the subspace diagram (splits of a peak, a stationary
mode's pole returned growing) and the window (a lightly damped starting pole's neighbourhood too
narrow for a strongly damped peak), handled in :mod:`whirlrig.analysis.ambient` and step 1.

For ``|sigma| T >> 1`` and a peak far above the background the std is the Ornstein-Uhlenbeck
limit ``var(sigma) = |sigma| / T``; for a mode narrower than a bin (``|sigma| T < 1``) the
finite-record expectation makes it smaller (about 0.6 of that at ``|sigma| T = 0.4``), as the
bound of the whole record is (:func:`whirlrig.analysis.simulate.record_bounds`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy.stats import chi2 as _chi2

from .bounds import tapered_geometric
from .uncertainty import ModalStd, modal_std_from_covariance

__all__ = ["AmbientFit", "fit_ambient_mode", "extra_pole_scores", "neighbourhood_hz", "neighbourhood_lr_limit",
           "neighbourhood_periodogram", "state_removal_bias"]


@dataclass(frozen=True)
class AmbientFit:
    """Result of :func:`fit_ambient_mode`: the pole [1/s], its std, the modal variance ``q`` and the
    background at the peak ``n0`` (per sample, along the shape), iterations and convergence."""

    lam: complex
    std: ModalStd
    q: float
    n0: float
    n_iter: int
    converged: bool
    peak_ratio: float = math.nan     # the fitted peak over the background at the mode's frequency
    nll: float = math.nan            # the Whittle negative log-likelihood at the estimate
    nll_without: float = math.nan    # ... of the same bins without this mode (the other poles held)
    centre: complex = complex(math.nan, math.nan)   # the pole whose neighbourhood was fitted (its bins)

    @property
    def likelihood_ratio(self) -> float:
        """Twice the log-likelihood the mode's pole gains on its neighbourhood."""
        return 2.0 * (self.nll_without - self.nll)

    @property
    def peak_over_background(self) -> float:
        return self.peak_ratio


def neighbourhood_hz(lam: complex, duration_s: float) -> float:
    """Half-width [Hz] of the bins around a pole (module docstring, step 1)."""
    f = lam.imag / (2 * math.pi)
    w = max(30 * abs(lam.real) / (2 * math.pi), 40.0 / duration_s)
    return float(min(w, 1.0, 0.4 * f))


def neighbourhood_lr_limit(lam: complex, centre: complex, duration_s: float, false_alarm: float) -> float:
    """The likelihood ratio a pole ``lam`` must reach on the neighbourhood around ``centre``: the
    ``false_alarm`` point of chi-square(4) shared among the neighbourhood's resolution cells (its
    width over the pole's half-power bandwidth, at least a bin: Bonferroni over where the pole could
    sit)."""
    W = neighbourhood_hz(centre, duration_s)
    cells = max(2 * W / max(abs(lam.real) / (2 * math.pi), 1.0 / duration_s), 1.0)
    return float(_chi2.isf(false_alarm / cells, 4))


class _Peak:
    """E_j and its derivatives for theta = (sigma_k, omega_k, q_k, p_k for each pole k, n0, n1)."""

    def __init__(self, N: int, dt: float, bins: np.ndarray, f0: float, n_poles: int = 1):
        self.N, self.dt, self.bins, self.K = N, dt, bins, n_poles
        self.df = bins * (1.0 / (N * dt)) - f0

    def parts(self, th):
        """Each pole's term ``q + 2 Re(c h)`` (K, nb) and the derivative columns (4 K + 2, nb)."""
        K, N, dt = self.K, self.N, self.dt
        P = th[:4 * K].reshape(K, 4)
        h, hd = _geometric_at_bins(np.exp((P[:, 0] + 1j * P[:, 1]) * dt), N, self.bins)
        c = (P[:, 2] - 1j * P[:, 3])[:, None]
        terms = P[:, 2:3] + 2.0 * np.real(c * h)
        dE = np.empty((4 * K + 2, self.bins.size))
        dE[0:4 * K:4] = N * 2 * np.real(c * dt * hd)
        dE[1:4 * K:4] = N * 2 * np.real(c * 1j * dt * hd)
        dE[2:4 * K:4] = N * (1.0 + 2.0 * np.real(h))
        dE[3:4 * K:4] = N * 2 * np.imag(h)
        dE[4 * K] = N
        dE[4 * K + 1] = N * self.df
        return terms, dE

    def eval(self, th):
        terms, dE = self.parts(th)
        return self.N * (terms.sum(axis=0) + th[-2] + th[-1] * self.df), dE


#: a pole decaying by more than this over the record (``|sigma| T``) takes the closed form of
#: :func:`_geometric_at_bins` (its cancellation stays below 1e-9 there; nearer zero decay the FFT)
CLOSED_FORM_DECAY = 5.0


def _geometric_at_bins(rho: np.ndarray, n: int, bins: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`whirlrig.analysis.bounds.tapered_geometric` at ``bins`` only: for a strongly decaying pole
    from the closed forms of ``sum x^m``, ``sum m x^m`` and ``sum m^2 x^m`` (m = 1 .. n - 1, with
    ``x^n = rho^n`` at every bin), O(bins) instead of an FFT of the record's length."""
    h = np.empty((rho.size, bins.size), complex)
    hd = np.empty_like(h)
    with np.errstate(divide="ignore"):
        closed = -np.log(np.abs(rho)) * n >= CLOSED_FORM_DECAY
    if np.any(~closed):
        H, Hd = tapered_geometric(rho[~closed], n)
        h[~closed], hd[~closed] = H[:, bins], Hd[:, bins]
    if np.any(closed):
        r = rho[closed][:, None]
        e = np.exp(-2j * np.pi * bins[None, :] / n)
        x = r * e
        xn, xn1 = r ** n, r ** (n - 1) / e          # x^n and x^(n-1) (e^n = 1)
        u = 1.0 - x
        s1 = (x - xn) / u
        a = (x - n * xn + (n - 1) * xn * x) / u ** 2
        b = x * (1 + x - n ** 2 * xn1 + (2 * n ** 2 - 2 * n - 1) * xn - (n - 1) ** 2 * xn * x) / u ** 3
        h[closed], hd[closed] = s1 - a / n, a - b / n
    return h, hd


def _nll(E, pz):
    return math.inf if np.any(E <= 0) else float(np.sum(np.log(E) + pz / E))


def _cov(F):
    d = np.sqrt(np.maximum(np.diag(F), 1e-300))
    return np.linalg.pinv(F / np.outer(d, d), rcond=1e-12, hermitian=True) / np.outer(d, d)


def neighbourhood_periodogram(y: np.ndarray, fs_hz: float, centre: complex, shape, others: Sequence[complex] = ()):
    """What a fit on the neighbourhood of the (stationary) pole ``centre`` sees: ``(f0, W, inside, bins, pz)``,
    its frequency and half-width [Hz] (:func:`neighbourhood_hz`), the ``others`` inside it made stationary,
    the periodogram bins within ``W`` of ``f0`` and the periodogram there of ``y`` projected on ``shape``;
    None where ``shape`` does not fit ``y``'s channels or the neighbourhood holds fewer than 10 bins."""
    L, N = y.shape
    phi = np.asarray(shape, complex).ravel()
    if phi.size != L or np.linalg.norm(phi) == 0:
        return None
    f0 = centre.imag / (2 * math.pi)
    W = neighbourhood_hz(centre, N * (1.0 / fs_hz))
    inside = [_stationary(o) for o in others if abs(abs(o.imag) / (2 * math.pi) - f0) < W]
    j = np.arange(1, N // 2)
    bins = j[np.abs(j * fs_hz / N - f0) <= W]
    if bins.size < 10:
        return None
    z = (phi.conj() / np.linalg.norm(phi)) @ y
    return f0, W, inside, bins, np.abs(np.fft.fft(z)[bins]) ** 2


def fit_ambient_mode(y: np.ndarray, fs_hz: float, lam: complex, shape, *, max_iter: int = 20,
                     others: Sequence[complex] = (), window_pole: complex | None = None,
                     skirts: bool = False, tap_window: tuple[int, int] | None = None,
                     hold_floor: bool = False) -> AmbientFit | None:
    """Whittle fit of one stationary mode's peak (module docstring); None if it cannot be made.

    Parameters
    ----------
    y : ndarray (L, N)
        The zero-mean stationary record the mode was identified on (decimated).
    fs_hz : float
    lam : complex
        The starting pole [1/s] (Im > 0; a growing pole starts at its mirror decay rate).
    shape : sequence of complex (L,)
        The mode shape the record is projected on.
    max_iter : int
        Fisher-scoring steps (0: the std at the starting pole).
    others : sequence of complex
        Starting poles of the other modes whose peaks share the neighbourhood: fitted jointly
        (module docstring, close modes); those outside it are ignored.
    window_pole : complex, optional
        The pole whose neighbourhood is fitted (default ``lam``): fits of different models on the
        same bins, to compare their likelihoods.
    skirts : bool
        Keep every pole of ``others``, also those outside the neighbourhood: their skirts across it
        are curved, which the linear background cannot follow (the likelihood-ratio search of
        :mod:`whirlrig.analysis.damped_search`, where a pole in the valley between two modes would
        otherwise stand in for their skirts).
    tap_window : (int, int), optional
        The samples over which a tap response was fitted, subtracted from the first on (the
        ambient record around a tap): the fit took up part of each mode's ambient response, and
        the pole returned is corrected for the periodogram that leaves (:func:`state_removal_bias`).
    hold_floor : bool
        Where the background ``n0`` sits at its floor and the scoring step would take it below, take
        the step with ``n0`` held there (the bound active) instead of halving it until ``n0`` stays
        positive, which never happens: the fit then stalls at its start, 'converged' after one step
        (the background of a peak hundreds of thousands of times above the noise, DEV11 close_modes
        11003). Opt-in (the split test of :mod:`whirlrig.analysis.ambient_split`): the other callers'
        tuning rests on the stalling scoring (branch heavy10's projected steps, reverted in 2e8f389,
        8473b01, moved the joint fits of DEV10 coloured_forcing).
    """
    y = np.atleast_2d(np.asarray(y, float))
    N = y.shape[1]
    if not np.all(np.isfinite(np.asarray(shape, complex))):
        return None
    dt = 1.0 / fs_hz
    lam = _stationary(lam)
    centre = lam if window_pole is None else _stationary(window_pole)
    hood = neighbourhood_periodogram(y, fs_hz, centre, shape, others)
    if hood is None:
        return None
    f0, W, inside, bins, pz = hood
    outside = [_stationary(o) for o in others if skirts and not abs(abs(o.imag) / (2 * math.pi) - f0) < W]
    poles = [lam] + inside + outside
    model = _Peak(N, dt, bins, f0, len(poles))
    K = model.K
    th = _linear_start(model, poles, pz)
    n0_floor = 1e-9 * float(np.median(pz)) / N      # _linear_start's floor of the background
    # the poles outside the neighbourhood (``skirts``) keep their decay rate and frequency: the bins
    # see only their skirts, which do not determine them (free, one would move into the window)
    free = np.array([i for i in range(4 * K + 2) if not (i < 4 * K and i % 4 < 2 and i // 4 > len(inside))])
    E, dE = model.eval(th)
    nll = _nll(E, pz)
    n_it, converged = 0, max_iter == 0
    for n_it in range(1, max_iter + 1):
        F = (dE / E) @ (dE / E).T
        g = dE @ ((pz - E) / E**2)
        step = np.zeros_like(th)
        step[free] = _cov(F[np.ix_(free, free)]) @ g[free]
        if hold_floor and th[-2] <= 1.001 * n0_floor and step[-2] < 0:
            act = free[free != 4 * K]
            step[:] = 0.0
            step[act] = _cov(F[np.ix_(act, act)]) @ g[act]
        a, better = 1.0, False
        for _ in range(10):
            cand = th + a * step
            P = cand[:4 * K].reshape(K, 4)
            if np.all(P[:, 0] < -1e-6 * np.abs(P[:, 1])) and np.all(P[:, 2] > 0) and cand[-2] > 0:
                E2, dE2 = model.eval(cand)
                nll2 = _nll(E2, pz)
                if nll2 <= nll:
                    better = True
                    break
            a *= 0.5
        if not better:
            converged = True
            break
        gain = nll - nll2
        th, E, dE, nll = cand, E2, dE2, nll2
        if gain < 1e-7 * max(abs(nll), 1.0):
            converged = True
            break
    lam_hat = complex(th[0], th[1])
    if window_pole is None and neighbourhood_hz(lam_hat, N * dt) > 1.25 * W:
        # the starting pole's damping set too narrow a neighbourhood for the fitted peak (a
        # subspace pole of a strongly damped mode often comes back lightly damped): fit again on
        # the fitted peak's own neighbourhood
        return fit_ambient_mode(y, fs_hz, lam_hat, shape, max_iter=max_iter, others=others, window_pole=lam_hat,
                                skirts=skirts, tap_window=tap_window, hold_floor=hold_floor)
    F = (dE / E) @ (dE / E).T
    cov = _cov(F[np.ix_(free, free)])
    if tap_window is not None and 0 < tap_window[0] < N:
        bias = np.zeros_like(th)
        bias[free] = cov @ (dE[free] @ (state_removal_bias(th, K, N, dt, bins, *tap_window) / E ** 2))
        lam_hat = complex(min(th[0] - bias[0], -1e-6 * abs(th[1])), th[1] - bias[1])
    std = modal_std_from_covariance([lam_hat], cov[:2, :2])[0]
    i0 = int(np.argmin(np.abs(model.df - (lam_hat.imag - centre.imag) / (2 * math.pi))))
    terms, _ = model.parts(th)
    bg = N * (th[-2] + th[-1] * model.df[i0] + terms[1:, i0].sum())   # the other modes' peaks count as background
    ratio = float(N * terms[0, i0] / bg) if bg > 0 else math.inf
    rest = _Peak(N, dt, bins, f0, K - 1)
    fitted = [complex(th[4 * k], th[4 * k + 1]) for k in range(1, K)]
    nll0 = _nll(rest.eval(_linear_start(rest, fitted, pz, n_irls=10))[0], pz)
    return AmbientFit(lam_hat, std, float(th[2]), float(th[-2]), n_it, converged, ratio, nll, nll0, centre)


def extra_pole_scores(y: np.ndarray, fs_hz: float, lam: complex, shape, candidates: Sequence[complex], *,
                      others: Sequence[complex] = ()) -> np.ndarray | None:
    """Rao's score statistic for one more pole at each of ``candidates`` on the neighbourhood of the
    fitted pole ``lam`` (along ``shape``, the ``others`` in it modelled as in :func:`fit_ambient_mode`);
    None if the neighbourhood has too few bins.

    The null model is the poles held, their variances and the background by the linear start (the
    Whittle estimate of the linear parameters). A new pole enters with variance ``q >= 0`` and
    ``p``; at ``q = p = 0`` the score of the Whittle likelihood along its columns ``g`` is
    ``s = sum_j (I_j - E_j) g_j / E_j^2``, with information ``sum_j g_j g_j^T / E_j^2``, both taken
    orthogonal (in that metric) to the null model's own parameter columns (the efficient score: the
    nuisance parameters at their estimate). The statistic ``s^T I^-1 s`` is chi-square(2) under the
    null at a given candidate, and set to 0 where the score lowers ``q`` (no peak there). It costs
    one linear start, against a Fisher-scoring fit of two poles per candidate: a screen for
    :mod:`whirlrig.analysis.ambient_split`, whose likelihood-ratio test decides."""
    y = np.atleast_2d(np.asarray(y, float))
    N = y.shape[1]
    dt = 1.0 / fs_hz
    lam = _stationary(lam)
    hood = neighbourhood_periodogram(y, fs_hz, lam, shape, others)
    if hood is None:
        return None
    f0, _W, inside, bins, pz = hood
    model = _Peak(N, dt, bins, f0, 1 + len(inside))
    th = _linear_start(model, [lam] + inside, pz)
    E, dE = model.eval(th)
    if np.any(E <= 0):
        return None
    A = (dE / E).T                                   # the null model's columns, whitened (nb, P)
    Q, _ = np.linalg.qr(A)
    r = (pz - E) / E
    cand = [_stationary(c) for c in candidates]
    h, _hd = _geometric_at_bins(np.exp(np.array(cand) * dt), N, bins)
    Gq = N * (1.0 + 2.0 * np.real(h)) / E            # (candidates, nb): the columns of q and p
    Gp = N * 2.0 * np.imag(h) / E
    Gq, Gp = Gq - (Gq @ Q) @ Q.T, Gp - (Gp @ Q) @ Q.T  # orthogonal to the nuisance columns
    sq, sp = Gq @ r, Gp @ r
    a, b, c = np.sum(Gq * Gq, axis=1), np.sum(Gq * Gp, axis=1), np.sum(Gp * Gp, axis=1)
    det = a * c - b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        stat = (c * sq * sq - 2 * b * sq * sp + a * sp * sp) / det
    return np.where((sq > 0) & (det > 0) & np.isfinite(stat), stat, 0.0)


def state_removal_bias(th: np.ndarray, K: int, N: int, dt: float, bins: np.ndarray, n0: int, n1: int) -> np.ndarray:
    """What subtracting a tap response fitted over samples ``n0 .. n1`` does to the expected periodogram.

    Around a tap the fitted tap response is subtracted from the window's start ``n0`` on. The fit
    (a generalised least squares in the turbulence response, :mod:`whirlrig.analysis.whitened_fit`)
    takes up two parts of each mode's ambient response ``z`` with it:

    * its amplitudes cannot tell the tap's from the ambient modal state ``z_n0``, which decays along
      the same exponential: ``rho^m z_n0`` (``m = n - n0``) is removed, and what is left after ``n0``
      is the forced response from rest;
    * its decay rate and frequency take up the projection of the innovations ``e`` of the window on
      the pole's derivative ``m rho^m`` (whitened, ``rho^m``): ``s m rho^m`` is removed, with
      ``s = sum_(m=1)^(K-1) conj(rho)^m e_(n0+m) / G``, ``G = sum_(m=1)^(K-1) |rho|^2m``,
      ``K = n1 - n0``, ``E|e|^2 = q (1 - |rho|^2)``.

    With the model's covariances (``E z_(n0+m) conj(z_n0) = c rho^m``, ``m >= 1``; ``q`` at 0, the
    conjugates before ``n0``; ``c = q - i p``) the expected ordinate changes by (phases at ``n0`` cancel;
    ``x = rho e^(-i w_j)``, ``M = N - n0``)

        dE_j = q |S0|^2 - 2 Re(conj(S0) (q + c sum_(m=1)^(M-1) x^m + conj(c) sum_(m=1)^(n0) conj(x)^m))
               + E|e|^2 / G (|S1|^2 - 2 Re(conj(S1) sum_(m=1)^(M-1) min(m, K - 1) x^m)),
        S0 = sum_(m=0)^(M-1) x^m,   S1 = sum_(m=0)^(M-1) m x^m.

    Near the peak the first line is ``-3 / (2 |sigma| T)`` of the peak at its centre and
    ``+1 / (2 |sigma| T)`` on its skirts: a broader peak, whose Whittle fit returns a decay rate too
    large (DEV7: the backward mode's ambient estimate around a tap 0.6 of its std high on average over
    91 records, against 0.0 on the same records' ambient response without the tap). The fit's
    first-order bias ``F^-1 sum_j dE_j/dtheta dE_j / E_j^2`` is taken off the pole.
    """
    P = th[:4 * K].reshape(K, 4)
    rho = np.exp((P[:, 0] + 1j * P[:, 1]) * dt)[:, None]
    x = rho * np.exp(-2j * np.pi * bins[None, :] / N)
    M, Kw = N - n0, max(n1 - n0, 2)
    q, c = P[:, 2:3], (P[:, 2] - 1j * P[:, 3])[:, None]
    s0 = _geo(x, 0, M - 1)
    state = q * np.abs(s0) ** 2 - 2.0 * np.real(np.conj(s0) * (q + c * _geo(x, 1, M - 1) + np.conj(c) * _geo(np.conj(x), 1, n0)))
    r2 = np.abs(rho) ** 2
    G = r2 * (1.0 - r2 ** (Kw - 1)) / (1.0 - r2)
    s1 = _mgeo(x, M - 1)
    s2 = _mgeo(x, Kw - 1) + (Kw - 1) * _geo(x, Kw, M - 1)
    pole = q * (1.0 - r2) / G * (np.abs(s1) ** 2 - 2.0 * np.real(np.conj(s1) * s2))
    return np.sum(state + pole, axis=0)


def _geo(x, a: int, b: int):
    """``sum_(m=a)^b x^m`` (0 if ``b < a``)."""
    return (x ** a - x ** (b + 1)) / (1.0 - x) if b >= a else np.zeros_like(x)


def _mgeo(x, b: int):
    """``sum_(m=0)^b m x^m``."""
    return x * (1.0 - (b + 1) * x ** b + b * x ** (b + 1)) / (1.0 - x) ** 2


def _stationary(lam: complex) -> complex:
    """The pole as a stationary one (a growing pole at its mirror decay rate, Im > 0)."""
    return complex(-max(abs(lam.real), 1e-6 * abs(lam)), abs(lam.imag))


def _linear_start(model: _Peak, poles, pz, n_irls: int = 3) -> np.ndarray:
    """Step 2: ``q_k``, ``p_k``, ``n0``, ``n1`` by reweighted least squares with the poles fixed
    (iterated, the Whittle maximum-likelihood estimate of these linear parameters)."""
    K, N = model.K, model.N
    th = np.zeros(4 * K + 2)
    th[0:4 * K:4] = [p.real for p in poles]
    th[1:4 * K:4] = [p.imag for p in poles]
    lin = np.r_[np.arange(4 * K).reshape(K, 4)[:, 2:].ravel(), 4 * K, 4 * K + 1]
    probe = th.copy()
    probe[2:4 * K:4] = 1.0
    _E, dE = model.eval(probe)
    A = dE[lin].T
    w = np.full(pz.size, 1.0 / max(float(np.median(pz)), 1e-300))
    for _ in range(n_irls):
        coef, *_ = np.linalg.lstsq(A * w[:, None], pz * w, rcond=None)
        th[lin] = coef
        th[2:4 * K:4] = np.maximum(th[2:4 * K:4], 1e-300)
        th[-2] = max(th[-2], 1e-9 * float(np.median(pz)) / N)
        E = A @ th[lin]
        if np.any(E <= 0):
            th[3:4 * K:4] = 0.0
            th[-1] = 0.0
            E = A @ th[lin]
        w = 1.0 / np.maximum(E, 1e-300)
    return th
