"""Two close modes on one ambient peak: the split test of an ambient mode's peak.

Two lightly damped modes closer than a few per cent (a backward mode and a planar one 3-8 % away, two
backward modes) share one spectral peak when their half-power bands nearly touch. The subspace diagram
of a whole ambient record often returns one pole for the pair, at the stronger one, with a damping that
takes up part of the spread (DEV11 close_modes 11011: the 0.70 % backward mode at 2.244 Hz lost beside
the 0.38 % planar one at 2.349 Hz, reported at 0.77 %). The diagram has no cluster for the weaker one,
so the record is asked for it explicitly (as :mod:`whirlrig.analysis.close_neighbour` does around a
tap), for each ambient mode ``m``:

1. the Whittle likelihood of ``m``'s neighbourhood along ``m``'s shape
   (:func:`whirlrig.analysis.whittle.fit_ambient_mode`) with one more pole, started at
   ``START_OFFSETS`` on either side at ``START_DAMPING``, ``m``'s pole and the other modes' fitted
   jointly; the most likely fit is kept;
2. the test: twice the log-likelihood the extra pole gains over the nested model without it (the other
   poles held) is chi-square(4) at a given place; the starts let it sit anywhere in the neighbourhood,
   so the false-alarm level ``FALSE_ALARM`` is shared among its resolution cells
   (:func:`whirlrig.analysis.whittle.neighbourhood_lr_limit`, as for any ambient pole);
3. the pair must be resolvable: the two poles farther apart than the sum of their half-power
   half-widths ``f1 zeta1 + f2 zeta2`` (``RESOLVED``). Closer, the two poles are one peak's shape, not
   two modes: a single strongly damped mode's peak is not exactly the single-pole model's (the
   skirt of a neighbour, the linear background), and a second pole inside its band fills that misfit
   (DEV11 close_modes 11081: the 5.1 % forward mode at 2.92 Hz took a second pole 0.036 Hz away,
   at 6.3 %, likelihood ratio 4.5 times the limit; the half-widths sum to 0.33 Hz);
4. the extra pole must have moved from its start (a fit no step improves is held there by the
   constraints), stand on a peak ``MIN_PEAK_RATIO`` times its background (the other poles' peaks
   counted as background), have a damping in the plausible range that the record determines (at
   least twice its std, as any ambient mode off a clear peak: ``ambient._unsupported``), and lie
   within ``SEARCH_REL`` of ``m``.

A pole that passes is reported (method ``ssi+whittle split``) with the joint fit's estimate and std
(the Fisher information of the two-pole model), its shape the principal direction of the record's
cross-spectral matrix over its own half-power band (its whirl tag); ``m`` is fitted again with it in
the model (its damping no longer takes up the spread). At most one split per mode, each mode once.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .modes import Mode, whirl_fields
from .whittle import fit_ambient_mode, neighbourhood_lr_limit

__all__ = ["split_peaks", "resolvable"]

#: relative offsets of the extra pole's starts from the mode's frequency (the close pairs of the
#: evaluation set: 3-8 % apart)
START_OFFSETS = (-0.04, 0.04)
#: damping ratio of the starts (the rig's lightly damped modes: 0.2-2 %)
START_DAMPING = 0.008
#: false-alarm probability of one mode's split test
FALSE_ALARM = 1e-3
#: the extra pole's fitted peak over its background (as for a close neighbour around a tap)
MIN_PEAK_RATIO = 2.0
#: the extra pole is searched within this relative distance of the mode
SEARCH_REL = 0.1
#: two poles are resolved when this many times the sum of their half-power half-widths apart
RESOLVED = 1.0


def _pole(f_hz: float, zeta: float) -> complex:
    w = 2 * math.pi * f_hz
    return complex(-zeta * w, w * math.sqrt(1 - zeta * zeta))


def resolvable(lam1: complex, lam2: complex) -> bool:
    """Two poles farther apart in frequency than ``RESOLVED`` times the sum of their half-power
    half-widths ``|Re lam| / 2 pi`` (``f zeta``): two peaks, not one peak's shape (step 3)."""
    df = abs(lam1.imag - lam2.imag) / (2 * math.pi)
    return df > RESOLVED * (abs(lam1.real) + abs(lam2.real)) / (2 * math.pi)


def _shape(y: np.ndarray, fs_hz: float, lam: complex) -> np.ndarray:
    """Principal direction of the cross-spectral matrix over the pole's half-power band (at least the
    two bins either side of its frequency)."""
    L, N = y.shape
    Yf = np.fft.rfft(y, axis=1)
    fb = np.arange(Yf.shape[1]) * fs_hz / N
    f, hw = lam.imag / (2 * math.pi), max(abs(lam.real) / (2 * math.pi), 2.0 * fs_hz / N)
    sel = np.abs(fb - f) <= hw
    _w, v = np.linalg.eigh(Yf[:, sel] @ Yf[:, sel].conj().T)
    return v[:, -1]


def _best_split(p, m: Mode, others):
    """Steps 1-2: the most likely fit of one more pole beside ``m`` and its likelihood ratio against
    ``m``'s pole alone fitted on the same bins (both fits free; None, nan if no fit)."""
    base = fit_ambient_mode(p.y, p.fs_hz, m.lam, m.shape, others=others, hold_floor=True)
    if base is None:
        return None, math.nan
    best = None
    for r in START_OFFSETS:
        fit = fit_ambient_mode(p.y, p.fs_hz, _pole(m.frequency_hz * (1 + r), START_DAMPING), m.shape,
                               others=[base.lam, *others], window_pole=base.lam, hold_floor=True)
        if fit is not None and (best is None or fit.nll < best.nll):
            best = fit
    if best is None:
        return None, math.nan
    # the nested model: m's pole alone, refitted on the same bins. Not only the other poles held where
    # the two-pole fit left them (the fit's own ratio): a one-pole fit that stopped short of its maximum
    # would credit the extra pole with what refitting the first gains (the smaller ratio is taken)
    null = fit_ambient_mode(p.y, p.fs_hz, base.lam, m.shape, others=others, window_pole=best.centre, hold_floor=True)
    lr = best.likelihood_ratio if null is None else min(best.likelihood_ratio, 2.0 * (null.nll - best.nll))
    return best, lr


def split_peaks(p, modes, names, rotation, damping_limits, diag) -> list[Mode]:
    """The ambient ``modes`` of the prepared (high-passed) record ``p`` with the second modes their
    peaks hold (module docstring); the tests in ``diag["split_tests"]``."""
    T = p.y.shape[1] / p.fs_hz
    lo, hi = damping_limits
    out = list(modes)
    tests = diag.setdefault("split_tests", [])
    for m in list(modes):
        if not m.damping_ratio > 0:     # a growing mode's signed estimate is the subspace method's, not a fit's
            continue
        others = [o.lam for o in out if o is not m]
        fit, lr = _best_split(p, m, others)
        if fit is None:
            continue
        f, z = fit.lam.imag / (2 * math.pi), -fit.lam.real / abs(fit.lam)
        s = fit.std.damping_ratio_std
        test = dict(near_hz=m.frequency_hz, frequency_hz=f, damping_ratio=z, damping_ratio_std=s,
                    likelihood_ratio=lr,
                    limit=neighbourhood_lr_limit(fit.lam, fit.centre, T, FALSE_ALARM), n_iter=fit.n_iter,
                    peak_ratio=fit.peak_ratio)
        tests.append(test)
        ok = (lr >= test["limit"] and fit.n_iter >= 2 and fit.peak_ratio >= MIN_PEAK_RATIO
              and abs(f / m.frequency_hz - 1) < SEARCH_REL and max(lo, 0.0) < z <= hi and z >= 2 * s
              and all(resolvable(fit.lam, o.lam) for o in out))
        if not ok:
            continue
        # the mode fitted again with the extra pole in the model
        again = fit_ambient_mode(p.y, p.fs_hz, m.lam, m.shape, others=[fit.lam, *others], hold_floor=True)
        if again is None or not resolvable(fit.lam, again.lam):
            continue
        shape = _shape(p.y, p.fs_hz, fit.lam)
        whirl, ph, rr = whirl_fields(shape, names, rotation)
        new = Mode(float(f), float(z), tuple(complex(x) for x in shape), tuple(names), whirl, "ssi+whittle split",
                   float(fit.std.frequency_std_hz), float(s), None, ph, rr)
        moved = dataclasses.replace(m, frequency_hz=float(again.lam.imag / (2 * math.pi)),
                                    damping_ratio=float(-again.lam.real / abs(again.lam)),
                                    frequency_std_hz=float(again.std.frequency_std_hz),
                                    damping_ratio_std=float(again.std.damping_ratio_std))
        test["reported"] = True
        out = [moved if o is m else o for o in out] + [new]
    return out
