"""One more mode? The likelihood-ratio search for a strongly damped mode the subspace diagram missed.

A strongly damped (2-6 %), weakly excited mode of an ambient record has a broad, low spectral peak:
its subspace poles wander from order to order (no persistent cluster), or its cluster's pole comes
back near zero damping on a bump of the peak and the fit started there stays on the bump. What
tells such a peak from the coloured background is its likelihood over its many bins. So, once the
ambient modes are fitted, the model "these modes plus one more" is fitted along the whole band and
compared with the model without it (the nested models of :func:`whirlrig.analysis.whittle.fit_ambient_mode`,
``likelihood_ratio``: twice the log-likelihood the extra pole gains, the other poles held):

1. starts on a geometric grid of frequencies (``GRID_STEP`` apart) at ``START_DAMPING``, away from
   the modes' own peaks; the shape at each start is the principal direction of the cross-spectral
   matrix over the half-power band of such a mode (frequency-domain decomposition); only the starts
   on a bump of that principal spectrum are fitted (:func:`_bumps`: a cheap screen of where to look,
   the test is step 3; on the DEV5 records the missed modes stood 2.1-6.6 times above the chord,
   the screen asks 1.5);
2. each start's Whittle fit (its neighbourhood, the known modes in it fitted jointly); the
   converged fits deduplicated (one per half-power band);
3. the test: twice the log-likelihood gain is chi-square with 4 degrees of freedom (decay rate,
   frequency, ``q``, ``p``) for a pole at a given place; the search puts it where the realisation
   is most favourable, so the false-alarm level ``FALSE_ALARM`` is shared (Bonferroni) among the
   band's resolution cells of the fitted pole (the band over its half-power bandwidth) and the
   shape's 2 (L - 1) real parameters chosen from the data are added to the degrees of freedom;
4. a candidate past that limit is a mode when the record determines its damping (std at most
   half of it) inside the plausible range and it stands on a peak of its own, ``MIN_SEARCHED_PEAK``
   times its background (the diagram's clusters need 2: their persistence over the model orders
   supports them, a searched pole has none). A hump of a coloured forcing spectrum (8-20 % damped)
   under a mode's skirt is fitted as a 4-5 % pole that raises the likelihood over its many bins while
   it stands hardly above its background (DEV12 coloured_forcing 12032: 3.47 Hz, 4.7 +- 1.8 %, 2.05
   times; DEV10 10007: 2.73 Hz, 4.4 +- 1.3 %, 2.03 times); the 37 true modes the search reported on
   DEV9-DEV12 (100 records per category) stood at least 3.6 times above theirs.

Calibration of the level: on the development records without such a mode (module tests and the
DEV sets), see ``tests/analysis/test_identify_round5_ambient.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy.stats import chi2 as _chi2

from .whittle import AmbientFit, fit_ambient_mode, neighbourhood_hz

__all__ = ["DampedCandidate", "MIN_SEARCHED_PEAK", "damped_candidates"]

#: damping ratio of the starts (the rig's forward modes: 1.5-7.5 %)
START_DAMPING = 0.03
#: ratio between neighbouring start frequencies
GRID_STEP = 1.04
#: false-alarm probability of the search over one record
FALSE_ALARM = 1e-3
#: a searched mode's fitted peak over its background (power ratio; step 4 of the module docstring)
MIN_SEARCHED_PEAK = 3.0


@dataclass(frozen=True)
class DampedCandidate:
    """A pole the search found: its fit, the shape it was fitted along, its likelihood ratio, the limit,
    and the known pole it replaces (:func:`_nested_lr`)."""

    fit: AmbientFit
    shape: np.ndarray
    likelihood_ratio: float
    limit: float
    replaces: complex | None = None     # a known pole that, refitted without the candidate, moved to its peak

    @property
    def frequency_hz(self) -> float:
        return self.fit.lam.imag / (2 * math.pi)

    @property
    def damping_ratio(self) -> float:
        return -self.fit.lam.real / abs(self.fit.lam)


def _shapes(y: np.ndarray, fs_hz: float, freqs: np.ndarray, half_width: float) -> tuple[np.ndarray, np.ndarray]:
    """Principal direction of the cross-spectral matrix summed over ``f (1 +- half_width)``, per start
    (K, L), and its eigenvalue per bin (K,)."""
    L, N = y.shape
    Yf = np.fft.rfft(y, axis=1)
    fb = np.arange(Yf.shape[1]) * fs_hz / N
    out = np.empty((freqs.size, L), complex)
    power = np.zeros(freqs.size)
    for k, f in enumerate(freqs):
        sel = np.abs(fb - f) <= half_width * f
        if not np.any(sel):
            continue
        w, v = np.linalg.eigh(Yf[:, sel] @ Yf[:, sel].conj().T)
        out[k], power[k] = v[:, -1], w[-1] / np.count_nonzero(sel)
    return out, power


#: a start needs its smoothed power this far above the chord of its neighbours ``CHORD_STEPS`` grid
#: steps either side (log ratio: 1.5 times)
CHORD_LOG_RATIO = math.log(1.5)
CHORD_STEPS = 3


def _bumps(power: np.ndarray) -> np.ndarray:
    """Indices of the starts on a bump of the smoothed principal spectrum: its log stands
    ``CHORD_LOG_RATIO`` above the chord between its neighbours (a mode's peak is concave there; a
    valley between two modes' skirts, or a skirt, is not), one start per bump (its highest)."""
    k = CHORD_STEPS
    lp = np.log(np.maximum(power, 1e-300))
    ch = np.full(lp.size, -np.inf)
    if lp.size > 2 * k:
        ch[k:-k] = lp[k:-k] - 0.5 * (lp[:-2 * k] + lp[2 * k:])
    up = ch >= CHORD_LOG_RATIO
    return np.array([i for i in np.flatnonzero(up)
                     if (i == 0 or not up[i - 1] or ch[i] >= ch[i - 1]) and (i + 1 == lp.size or not up[i + 1] or ch[i] > ch[i + 1])],
                    dtype=int)


def _limit(fit: AmbientFit, band_hz: tuple[float, float], T: float, n_channels: int) -> float:
    """The likelihood ratio the search's best pole must pass (module docstring, step 3)."""
    bw = max(abs(fit.lam.real) / (2 * math.pi), 1.0 / T)
    cells = max((band_hz[1] - band_hz[0]) / (2 * bw), 1.0)
    return float(_chi2.isf(FALSE_ALARM / cells, 4 + 2 * (n_channels - 1)))


def damped_candidates(y: np.ndarray, fs_hz: float, band_hz: tuple[float, float], known: Sequence[complex],
                      avoid: Sequence[tuple[float, float]] = ()) -> list[DampedCandidate]:
    """The search's fitted poles (module docstring, steps 1-3), most likely first.

    Parameters
    ----------
    y : ndarray (L, N)
        The high-passed stationary record the modes were identified on.
    fs_hz : float
    band_hz : (float, float)
        Where to search [Hz].
    known : sequence of complex
        Poles of the modes already in the model [1/s].
    avoid : sequence of (f_lo, f_hi)
        Frequency intervals where no start is placed (the known modes' own peaks).
    """
    y = np.atleast_2d(np.asarray(y, float))
    L, N = y.shape
    T = N / fs_hz
    lo, hi = band_hz
    freqs = lo * GRID_STEP ** np.arange(int(math.log(hi / lo) / math.log(GRID_STEP)) + 1)
    shapes, power = _shapes(y, fs_hz, freqs, START_DAMPING)
    idx = [i for i in _bumps(power) if not any(a <= freqs[i] <= b for a, b in avoid)]
    freqs, shapes = freqs[idx], shapes[idx]
    out: list[DampedCandidate] = []
    for f, phi in zip(freqs, shapes):
        w = 2 * math.pi * f
        lam0 = complex(-START_DAMPING * w, w * math.sqrt(1 - START_DAMPING ** 2))
        fit = fit_ambient_mode(y, fs_hz, lam0, phi, others=list(known))
        if fit is None or not _moved(fit, lam0) or not math.isfinite(fit.likelihood_ratio):
            continue
        fc = fit.lam.imag / (2 * math.pi)
        if not (lo <= fc <= hi) or any(a <= fc <= b for a, b in avoid):
            continue
        limit = _limit(fit, band_hz, T, L)
        lr, replaces = fit.likelihood_ratio, None
        if lr >= limit:
            lr, replaces = _nested_lr(y, fs_hz, fit, phi, known)
        if lr >= limit:
            lr = min(lr, _lr_with_skirts(y, fs_hz, fit, phi, [k for k in known if k != replaces]))
        cand = DampedCandidate(fit, phi, float(lr), limit, replaces)
        dup = next((k for k, c in enumerate(out) if abs(c.frequency_hz - fc) < max(_bw(fit.lam), 1.0 / T)), None)
        if dup is None:
            out.append(cand)
        elif cand.likelihood_ratio > out[dup].likelihood_ratio:
            out[dup] = cand
    return sorted(out, key=lambda c: -c.likelihood_ratio)


def _bw(lam: complex) -> float:
    return abs(lam.real) / (2 * math.pi)


def _moved(fit: AmbientFit, lam0: complex) -> bool:
    """The fit converged away from its start. Fisher scoring that accepts no step from the start is
    held there by a constraint (the background at its floor, the modal variance at zero: a pole
    standing in for the curved skirts of modes outside the neighbourhood), where the likelihood ratio
    of the nested models is not chi-square (a maximum on the boundary, not inside)."""
    return fit.converged and abs(fit.lam - lam0) > 1e-9 * abs(lam0)


def _nested_lr(y, fs_hz: float, fit: AmbientFit, phi, known: Sequence[complex]) -> tuple[float, complex | None]:
    """Twice the log-likelihood the candidate gains over the model without it, refitted: on the same bins
    and along the same shape, the nearest known pole in the neighbourhood free to move (with the others),
    or, with none there, the background alone (``fit.likelihood_ratio``); and the known pole that, free,
    moved to the candidate's peak (it stood for that peak: the candidate replaces it), or None."""
    f0 = fit.centre.imag / (2 * math.pi)
    W = neighbourhood_hz(fit.centre, y.shape[1] / fs_hz)
    near = sorted((k for k in known if abs(abs(k.imag) / (2 * math.pi) - f0) < W),
                  key=lambda k: abs(abs(k.imag) / (2 * math.pi) - f0))
    if not near:
        return float(fit.likelihood_ratio), None
    null = fit_ambient_mode(y, fs_hz, near[0], phi, others=[k for k in known if k != near[0]], window_pole=fit.centre)
    if null is None:
        return float(fit.likelihood_ratio), None
    if abs(null.lam.imag - fit.lam.imag) < abs(null.lam.imag - abs(near[0].imag)):
        return float(fit.likelihood_ratio), near[0]
    return float(min(fit.likelihood_ratio, 2 * (null.nll - fit.nll))), None


def _lr_with_skirts(y, fs_hz: float, fit: AmbientFit, phi, known: Sequence[complex]) -> float:
    """The candidate's likelihood ratio with the skirts of the known modes outside its neighbourhood in
    both models (their poles held, their amplitudes fitted): between two modes the curved skirts make a
    valley the linear background cannot follow, and a broad pole there stands in for them (DEV5
    low_negative_damping 5029: a 2.9 % pole at 3.04 Hz between modes at 2.06 and 4.21 Hz)."""
    f0, W = fit.centre.imag / (2 * math.pi), neighbourhood_hz(fit.centre, y.shape[1] / fs_hz)
    if all(abs(abs(k.imag) / (2 * math.pi) - f0) < W for k in known):    # no skirts: the same model
        return float(fit.likelihood_ratio)
    alt = fit_ambient_mode(y, fs_hz, fit.lam, phi, others=list(known), window_pole=fit.centre, skirts=True)
    return -math.inf if alt is None else float(alt.likelihood_ratio)
