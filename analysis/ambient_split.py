"""Two close modes on one ambient peak: the split test of an ambient mode's peak.

Two lightly damped modes closer than a few per cent (a backward mode and a planar one 3-8 % away, two
backward modes) share one spectral peak when their half-power bands nearly touch. The subspace diagram
of a whole ambient record often returns one pole for the pair, at the stronger one, with a damping that
takes up part of the spread (DEV11 close_modes 11011: the 0.70 % backward mode at 2.244 Hz lost beside
the 0.38 % planar one at 2.349 Hz, reported at 0.77 %). The diagram has no cluster for the weaker one,
so the record is asked for it explicitly (as :mod:`whirlrig.analysis.close_neighbour` does around a
tap), for each ambient mode ``m``:

0. a screen (for speed): Rao's score statistic for one more pole on ``m``'s neighbourhood, ``m``'s fit
   held, over a grid of candidates within ``SEARCH_REL`` that ``m`` resolves
   (:func:`whirlrig.analysis.whittle.extra_pole_scores`, one linear start); the fits below run only
   where it reaches ``SCREEN`` times the likelihood-ratio limit;
1. the Whittle likelihood of ``m``'s neighbourhood along ``m``'s shape
   (:func:`whirlrig.analysis.whittle.fit_ambient_mode`, the scoring with the background's floor as an
   active bound, ``hold_floor``) with one more pole, started at ``START_OFFSETS`` on either side at
   ``START_DAMPING``, ``m``'s pole and the other modes' fitted jointly; the most likely fit is kept;
2. the test: twice the log-likelihood the extra pole gains over the nested model, ``m``'s pole alone
   refitted on the same bins (:func:`_nested_lr`), is chi-square(4) for a pole at a given place; the
   starts let it sit anywhere in the neighbourhood, so the false-alarm level ``FALSE_ALARM`` is shared
   among its resolution cells (:func:`whirlrig.analysis.whittle.neighbourhood_lr_limit`, as for any
   ambient pole);
3. the pair must be resolvable (:func:`resolvable`): the two poles farther apart than the sum of their
   half-power half-widths ``f1 zeta1 + f2 zeta2``. Closer, the two poles are one peak's shape, not two
   modes: a single strongly damped mode's peak is not exactly the single-pole model's (the skirt of a
   neighbour, the linear background), and a second pole inside its band fills that misfit (DEV11
   close_modes 11081: the 5.1 % forward mode at 2.92 Hz took a second pole 0.036 Hz away, at 6.3 %;
   the half-widths sum to 0.33 Hz);
4. the extra pole must have moved from its start (a fit no step improves is held there by the
   constraints), stand on a peak ``MIN_PEAK_RATIO`` times its background (the other poles' peaks
   counted as background), have a damping in the plausible range that the record determines (at
   least twice its std, as any ambient mode off a clear peak: ``ambient._unsupported``), and lie
   within ``SEARCH_REL`` of ``m``; ``m`` refitted with it must be determined the same way.

A pole that passes is reported (method ``ssi+whittle split``) with the joint fit's estimate and std
(the Fisher information of the two-pole model), its shape the principal direction of the record's
cross-spectral matrix over its own half-power band (its whirl tag); ``m`` is reported from its refit
with it in the model (its damping no longer takes up the spread). Growing modes are not split (their
signed estimate is the subspace method's). The tests are in ``diagnostics["split_tests"]``.

5. A pole that passes every rule of step 4 and the nested test at the looser false-alarm level
   ``NUISANCE_FALSE_ALARM`` but not at ``FALSE_ALARM`` is a neighbour too weak to report whose peak
   still sits in ``m``'s neighbourhood (30 half-widths: a pair 6 % apart shares it). The single-pole
   fit then spreads ``m``'s pole over both peaks and reads its damping high against its std (DEV12
   close_modes 12006: the 0.62 % mode at 2.613 Hz read 1.13 +- 0.17 %, the weak 1.65 % neighbour at
   2.451 Hz under its skirt; the extra pole at 2.446 Hz, 1.24 +- 0.56 %, on a peak 3.2 times its
   background, nested likelihood ratio 25.8 against a report limit of 27.3). ``m`` is reported from its
   refit with the extra pole in the model (0.86 +- 0.17 % there), the extra pole is not: the test of a
   report guards against spurious modes, and the model of a mode's neighbourhood is a different
   decision (a nuisance pole the data support at 5 % costs the estimate little variance, a second peak
   left out of the model biases it). The screen of step 0 still applies (a mode whose fits do not run
   keeps its single-pole estimate).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .modes import Mode, whirl_fields
from .second_pole import start_pole
from .whittle import extra_pole_scores, fit_ambient_mode, neighbourhood_lr_limit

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
#: Fisher-scoring steps of the search's fits: a second pole on a peak of its own converged in 5 (DEV11
#: close_modes 11011); a fit still moving after 8 is wandering over a skirt, and the cut only lowers its
#: likelihood ratio (the test stays conservative). The search runs on every whole ambient record, whose
#: identify took 0.19 s on identify_speed's record: 20 steps from two starts cost 0.12 s there
SEARCH_ITER = 8
#: two poles are resolved when this many times the sum of their half-power half-widths apart
RESOLVED = 1.0
#: false-alarm probability of the extra pole as a nuisance of the mode's fit (step 5)
NUISANCE_FALSE_ALARM = 0.05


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
    """Step 1: the most likely fit of one more pole beside ``m`` (``m``'s pole, already its peak's fit,
    and the others fitted jointly with it), or None."""
    best = None
    for r in START_OFFSETS:
        fit = fit_ambient_mode(p.y, p.fs_hz, start_pole(m.frequency_hz * (1 + r), START_DAMPING), m.shape,
                               others=[m.lam, *others], window_pole=m.lam, hold_floor=True,
                               max_iter=SEARCH_ITER)
        if fit is not None and (best is None or fit.nll < best.nll):
            best = fit
    return best


#: the fits are made only where the score statistic of the screen (:func:`_screen`) reaches this fraction
#: of the likelihood-ratio limit (a screen for speed: two Fisher-scoring fits cost about 0.06 s, a third
#: of a whole ambient record's identify). At a clear second peak the score at zero variance runs above
#: the likelihood ratio at the fit: measured with no screen on DEV11 close_modes, record_length and
#: coloured_forcing (100 records each, 226 ambient modes), the two splits reported had scores of 2.3 and
#: 2.2 times the limit (close_modes 11011, 11037), and 2.2 % of all modes reach 0.75 of it. The score
#: assumes the first pole held; a second pole that moves it far (a bump of coloured forcing the pair
#: shares, likelihood ratios up to 16 times the limit at scores of 1.4 times it) was rejected by the
#: other rules on every such record
SCREEN = 0.75
#: the screen's grid: frequencies every ``GRID_STEP`` of the mode's within ``SEARCH_REL``, these dampings
GRID_STEP = 0.005
GRID_DAMPING = (0.008,)


def _screen(p, m: Mode, others) -> float:
    """The largest score statistic for one more pole resolvable from ``m`` within ``SEARCH_REL`` of it
    (:func:`whirlrig.analysis.whittle.extra_pole_scores`; 0 if none can be computed)."""
    rel = np.arange(-SEARCH_REL, SEARCH_REL + 1e-12, GRID_STEP)
    cands = [start_pole(m.frequency_hz * (1 + r), z) for r in rel for z in GRID_DAMPING]
    cands = [c for c in cands if resolvable(c, m.lam)]
    sc = extra_pole_scores(p.y, p.fs_hz, m.lam, m.shape, cands, others=others) if cands else None
    return 0.0 if sc is None or sc.size == 0 else float(np.max(sc))


def _nested_lr(p, m: Mode, others, fit) -> float:
    """Step 2: twice the log-likelihood the extra pole of ``fit`` gains over the nested model, ``m``'s
    pole alone refitted on the same bins. Not only the other poles held where the two-pole fit left
    them (the fit's own ratio): a one-pole fit that stopped short of its maximum would credit the
    extra pole with what refitting the first gains (the smaller of the two ratios is taken)."""
    null = fit_ambient_mode(p.y, p.fs_hz, m.lam, m.shape, others=others, window_pole=fit.centre, hold_floor=True)
    return fit.likelihood_ratio if null is None else min(fit.likelihood_ratio, 2.0 * (null.nll - fit.nll))


def _moved(m: Mode, again) -> Mode:
    """``m`` with the estimate and std of its refit ``again`` (the extra pole in the model)."""
    return dataclasses.replace(m, frequency_hz=float(again.lam.imag / (2 * math.pi)),
                               damping_ratio=float(-again.lam.real / abs(again.lam)),
                               frequency_std_hz=float(again.std.frequency_std_hz),
                               damping_ratio_std=float(again.std.damping_ratio_std))


def _in_pair_model(m: Mode, fit, again) -> Mode | None:
    """``m`` from its refit ``again`` with the extra pole of ``fit`` (step 5), or None where the refit
    does not determine it (as step 4's refit) or leaves it where it was."""
    if again is None or not resolvable(fit.lam, again.lam):
        return None
    z = -again.lam.real / abs(again.lam)
    if not (z > 0 and z >= 2 * again.std.damping_ratio_std):
        return None
    return _moved(m, again)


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
        score = _screen(p, m, others)
        if score < SCREEN * neighbourhood_lr_limit(m.lam, m.lam, T, FALSE_ALARM):
            tests.append(dict(near_hz=m.frequency_hz, score=score))
            continue
        fit = _best_split(p, m, others)
        if fit is None:
            continue
        f, z = fit.lam.imag / (2 * math.pi), -fit.lam.real / abs(fit.lam)
        s = fit.std.damping_ratio_std
        limit = neighbourhood_lr_limit(fit.lam, fit.centre, T, FALSE_ALARM)
        test = dict(near_hz=m.frequency_hz, score=score, frequency_hz=f, damping_ratio=z, damping_ratio_std=s,
                    likelihood_ratio=fit.likelihood_ratio, limit=limit, n_iter=fit.n_iter, peak_ratio=fit.peak_ratio)
        tests.append(test)
        # all but the likelihood ratio: a second mode's pole, were it strong enough to report
        like = (fit.n_iter >= 2 and fit.peak_ratio >= MIN_PEAK_RATIO and abs(f / m.frequency_hz - 1) < SEARCH_REL
                and max(lo, 0.0) < z <= hi and z >= 2 * s and all(resolvable(fit.lam, o.lam) for o in out))
        nuisance = neighbourhood_lr_limit(fit.lam, fit.centre, T, NUISANCE_FALSE_ALARM)
        if not (like and fit.likelihood_ratio >= nuisance):
            continue
        test["likelihood_ratio"] = lr = _nested_lr(p, m, others, fit)
        if not lr >= nuisance:
            continue
        # the mode fitted again with the extra pole in the model
        again = fit_ambient_mode(p.y, p.fs_hz, m.lam, m.shape, others=[fit.lam, *others], hold_floor=True)
        if not lr >= limit:
            # below the limit of a report, above the nuisance level: the mode from its refit with the
            # extra pole, which is not reported (_in_pair_model)
            moved = _in_pair_model(m, fit, again)
            test["nuisance_limit"] = nuisance
            if moved is not None:
                test["nuisance"] = True
                out = [moved if o is m else o for o in out]
            continue
        # both poles of the split determined: a pair the record does not resolve comes back as two broad
        # poles sharing the peak (DEV11 close_modes 11037 after its line was subtracted: 2.248 Hz
        # 2.9 +- 1.6 % and 2.100 Hz 3.4 +- 1.5 % for the pair at 2.113 and 2.207 Hz, 1.0-1.1 %, which
        # the line test then took for lines: the merged mode was lost)
        z_again = -again.lam.real / abs(again.lam) if again is not None else math.nan
        if again is None or not resolvable(fit.lam, again.lam) or not z_again >= 2 * again.std.damping_ratio_std:
            test["why_not"] = "the mode, refitted with the extra pole, is not determined"
            continue
        shape = _shape(p.y, p.fs_hz, fit.lam)
        whirl, ph, rr = whirl_fields(shape, names, rotation)
        new = Mode(float(f), float(z), tuple(complex(x) for x in shape), tuple(names), whirl, "ssi+whittle split",
                   float(fit.std.frequency_std_hz), float(s), None, ph, rr)
        moved = _moved(m, again)
        test["reported"] = True
        out = [moved if o is m else o for o in out] + [new]
    return out
