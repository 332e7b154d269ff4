"""A reported ambient mode's Whittle fit that stalled against the background's bound, finished.

The Fisher scoring of :func:`whirlrig.analysis.whittle.fit_ambient_mode` keeps the background
``n0`` positive by halving a step that would take it below zero. Started at a subspace pole off a
strongly damped mode's broad peak, the model's best background is negative (the peak's misplaced
Lorentzian over-fills one flank), each step wants ``n0`` across zero, the halved steps approach
the bound ever more slowly, and after ten halvings the fit is called converged - off the
likelihood's maximum, with ``n0`` a little above zero. On a synthetic 4.5 %-damped 3.8 Hz mode over
120 s started at 4.0 Hz 3 % (the test file's) the scoring stopped at 4.037 Hz 9.08 %, 44 below the
maximum in log-likelihood, which is at 3.730 Hz 4.18 %; on DEV11 low_negative_damping 11073 (a
4.18 %-damped forward mode at 3.836 Hz over 120 s, white forcing) it read 3.980 Hz 6.90 %, finished
3.851 Hz 4.55 % (9.1 gained).

The finish (:func:`bounded_fit`): the same model and bins, projected Fisher scoring - a parameter at
its bound that the gradient pushes out is held and the step taken in the others - in the peak's own
units, the background bounded at both ends of the window (a noise floor is positive across it, not
only at its centre). Its std is the inverse Fisher information at the estimate, as the scoring's.

Decision: only the estimate of a mode the pipeline already reports is finished (its frequency,
damping and their std); which modes are reported is not touched. The tenth round's projected step
inside the scoring also finished the screening fits, and a forcing bump's pole then passed as a mode
(DEV8 8004, DEV7 7028, the round-3 coloured-forcing test): a bump's and a mode's fitted peaks look
alike, and what tells them apart (stability over orders and record halves) is the screening's. The
finished pole must stay on the mode's own peak (within its half-power half-width of the reported
estimate, its width within a factor ``MAX_WIDTH_CHANGE`` of the reported one's), in the plausible
damping range, and gain at least ``MIN_GAIN`` in log-likelihood; a peak narrower than
``MIN_HALF_WIDTH_BINS`` bins is left to the rules of :mod:`whirlrig.analysis.ambient` near the
resolution (a pole's fit there runs towards zero decay, deliberately not taken).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .modes import Mode
from .preprocess import Prepared
from .uncertainty import modal_std_from_covariance
from .whittle import _cov, _linear_start, _nll, _Peak, _stationary, neighbourhood_periodogram

__all__ = ["finish_stalled", "bounded_fit", "MIN_GAIN"]

#: the log-likelihood a finished fit must gain over the stalled one (twice this is the likelihood
#: ratio: 2 x 3 = 6, beyond the 95 % point of chi-square(2) for the pole's two parameters)
MIN_GAIN = 3.0
#: a peak resolved over this many bins of half-power half-width (``|sigma| T / 2 pi``) is finished; a
#: narrower one is left to :mod:`whirlrig.analysis.ambient`'s rules near the resolution
MIN_HALF_WIDTH_BINS = 3.0
#: the finished peak's width stays within this factor of the reported one's: a stall leaves the pole off
#: the maximum of the same peak; a pole that narrows or widens more has gone to another feature within
#: the half-width (DEV11 rotor_lines_drift 11030: the 5.31 % forward mode at 3.784 Hz onto a line at 3.596 Hz,
#: 0.20 %, a gain of 595)
MAX_WIDTH_CHANGE = 2.0
#: at most this many projected scoring steps
MAX_STEPS = 50


@dataclasses.dataclass(frozen=True)
class BoundedFit:
    lam: complex
    frequency_std_hz: float
    damping_ratio_std: float
    nll: float
    nll_start: float
    n0: float
    q: float


def _problem(y, fs_hz, lam, shape, others, centre):
    hood = neighbourhood_periodogram(y, fs_hz, centre, shape, others)
    if hood is None:
        return None
    f0, _W, inside, bins, pz = hood
    poles = [_stationary(lam)] + inside
    return _Peak(y.shape[1], 1.0 / fs_hz, bins, f0, len(poles)), poles, pz


def bounded_fit(y: np.ndarray, fs_hz: float, lam: complex, shape, others, centre: complex,
                min_gain: float = 0.0) -> BoundedFit | None:
    """The Whittle fit of :func:`whirlrig.analysis.whittle.fit_ambient_mode`'s model on the bins around
    ``centre`` from the pole ``lam`` (the ``others`` in the neighbourhood fitted jointly), by projected
    Fisher scoring with the bounds held as bounds (decay rates negative, ``q >= 0``, the background >= 0 at
    both ends of the window) on parameters scaled to the peak (decay rate and frequency in units of the start's decay rate, ``q``, ``p`` of the
    peak's, ``n0``, ``n1`` of the median periodogram's). Its std is the inverse Fisher information at
    the estimate, as the scoring's. None where the first step's quadratic prediction of the gain is under
    a tenth of ``min_gain`` (the start is at the maximum: the cost of a fit that cannot gain is spared)."""
    y = np.atleast_2d(np.asarray(y, float))
    prob = _problem(y, fs_hz, lam, shape, others, centre)
    if prob is None:
        return None
    model, poles, pz = prob
    K, N = model.K, model.N
    th0 = _linear_start(model, poles, pz, n_irls=10)
    E0, _ = model.eval(th0)
    nll0 = _nll(E0, pz)
    if not math.isfinite(nll0):
        return None
    # x -> theta = th0 + T x: the poles' decay rate and frequency in units of the start's decay rate,
    # q and p in units of the start's q, the background by its values at the window's two ends (both
    # held >= 0 by a box bound: the background stays positive across the window, as a stationary
    # noise floor must)
    med = float(np.median(pz)) / N
    a, c = float(model.df[0]), float(model.df[-1])
    T = np.zeros((th0.size, th0.size))
    for k in range(K):
        s = max(abs(th0[4 * k]), 1e-6 * abs(th0[4 * k + 1]))
        T[4 * k, 4 * k] = T[4 * k + 1, 4 * k + 1] = s
        T[4 * k + 2, 4 * k + 2] = T[4 * k + 3, 4 * k + 3] = max(th0[4 * k + 2], med * 1e-6)
    n0, n1 = 4 * K, 4 * K + 1
    T[n0, n0], T[n0, n1] = med * c / (c - a), -med * a / (c - a)     # columns: b_lo, b_hi
    T[n1, n0], T[n1, n1] = -med / (c - a), med / (c - a)
    b_lo, b_hi = max(th0[n0] + th0[n1] * a, 0.0), max(th0[n0] + th0[n1] * c, 0.0)
    th0[n1] = (b_hi - b_lo) / (c - a)        # the start's background projected onto the bounds
    th0[n0] = b_lo - th0[n1] * a
    if not math.isfinite(_nll(model.eval(th0)[0], pz)):
        return None

    lo = np.full(th0.size, -np.inf)
    hi = np.full(th0.size, np.inf)
    for k in range(K):
        hi[4 * k] = (-1e-6 * abs(th0[4 * k + 1]) - th0[4 * k]) / T[4 * k, 4 * k]   # sigma <= -1e-6 |omega|
        lo[4 * k + 2] = -th0[4 * k + 2] / T[4 * k + 2, 4 * k + 2]                  # q >= 0
    lo[n0], lo[n1] = -b_lo / med, -b_hi / med                                        # the background's ends >= 0
    # projected Fisher scoring: the scoring step on the parameters off their bounds (those at a bound
    # that the gradient pushes out are held), clipped to the box, halved until the likelihood improves
    x = np.zeros(th0.size)
    th = th0.copy()
    E, dE = model.eval(th)
    nll = _nll(E, pz)
    for it in range(MAX_STEPS):
        G = T.T @ dE
        g = G @ ((pz - E) / E ** 2)                  # minus the gradient of the nll in x
        F = (G / E) @ (G / E).T
        held = ((x <= lo + 1e-12) & (g < 0)) | ((x >= hi - 1e-12) & (g > 0))
        free = np.flatnonzero(~held)
        step = np.zeros_like(x)
        step[free] = _cov(F[np.ix_(free, free)]) @ g[free]
        if it == 0 and 0.5 * float(g @ step) < 0.1 * min_gain:
            return None
        alpha, better = 1.0, False
        for _h in range(20):
            cand = np.clip(x + alpha * step, lo, hi)
            th2 = th0 + T @ cand
            E2, dE2 = model.eval(th2)
            nll2 = _nll(E2, pz)
            if nll2 < nll:
                better = True
                break
            alpha *= 0.5
        if not better:
            break
        gain = nll - nll2
        x, th, E, dE, nll = cand, th2, E2, dE2, nll2
        if gain < 1e-9 * max(abs(nll), 1.0):
            break
    if not math.isfinite(nll):
        return None
    F = (dE / E) @ (dE / E).T
    cov = _cov(F)
    lam_hat = complex(th[0], th[1])
    std = modal_std_from_covariance([lam_hat], cov[:2, :2])[0]
    return BoundedFit(lam_hat, float(std.frequency_std_hz), float(std.damping_ratio_std), nll, nll0,
                      float(th[-2]), float(th[2]))


def _finished(p: Prepared, m: Mode, others) -> BoundedFit | None:
    """The bounded fit of a reported mode's neighbourhood from its pole, if it gains ``MIN_GAIN`` over the
    best linear parameters at that pole (the reported fit's, or better) and stays on the mode's peak."""
    b = bounded_fit(p.y, p.fs_hz, m.lam, m.shape, others, _stationary(m.lam), min_gain=MIN_GAIN)
    if b is None or not (b.nll < b.nll_start - MIN_GAIN):
        return None
    f_old, f_new = m.frequency_hz, b.lam.imag / (2 * math.pi)
    half_width = abs(m.lam.real) / (2 * math.pi)
    if abs(f_new - f_old) > half_width or not (math.isfinite(b.damping_ratio_std) and b.damping_ratio_std > 0):
        return None
    return b


def finish_stalled(p: Prepared, modes, diag: dict, limits: tuple[float, float] = (-0.05, 0.1)) -> list[Mode]:
    """The reported ambient ``modes`` (of the high-passed record ``p`` the pipeline identified them on)
    with each stalled Whittle fit finished (module docstring); ``diag["stalled_fits"]`` lists them.
    ``limits``: the plausible damping range (``identify``'s ``damping_limits``); a mode outside it, or
    finished outside it, is left as it is (the screen decides on it as before)."""
    out = list(modes)
    T = p.y.shape[1] / p.fs_hz
    for i, m in enumerate(modes):
        if not 0 < m.damping_ratio <= limits[1] or not m.method.startswith("ssi"):
            continue    # a growing pole keeps its subspace estimate; a tap's modes are not ambient fits
        if abs(m.lam.real) * T < 2 * math.pi * MIN_HALF_WIDTH_BINS:
            continue
        b = _finished(p, m, [o.lam for o in modes if o is not m])
        if b is None:
            continue
        z = -b.lam.real / abs(b.lam)
        if not (0 < z <= limits[1] and m.damping_ratio / MAX_WIDTH_CHANGE <= z <= MAX_WIDTH_CHANGE * m.damping_ratio):
            continue
        diag.setdefault("stalled_fits", []).append(dict(
            frequency_hz=float(m.frequency_hz), damping_ratio=float(m.damping_ratio),
            finished_frequency_hz=float(b.lam.imag / (2 * math.pi)), finished_damping_ratio=float(z),
            log_likelihood_gain=float(b.nll_start - b.nll)))
        out[i] = dataclasses.replace(m, frequency_hz=float(b.lam.imag / (2 * math.pi)), damping_ratio=float(z),
                                     frequency_std_hz=b.frequency_std_hz, damping_ratio_std=b.damping_ratio_std)
    return out
