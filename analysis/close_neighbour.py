"""A close neighbour of a tap mode that the tap window cannot resolve, from the ambient response around it.

Two backward modes 0.05-0.1 Hz apart, both lightly damped: a tap at the hub excites the one far
more than the other (its amplitude often a tenth of its neighbour's), so the tap window's fit
finds the weaker pole with a damping std of 0.5-1.7 % and drops it, while the ambient response of
the rest of the record (100-300 s) drives both and determines the weaker one's damping to 0.2-0.3 %.
The subspace diagram of the ambient stretch merges the pair into one pole (its half-power bands
overlap), so the neighbour must be asked for explicitly (:func:`hidden_neighbours`):

1. for each tap mode, the Whittle likelihood of the ambient residual's periodogram
   (:func:`whirlrig.analysis.whittle.fit_ambient_mode`, along the tap mode's shape, on the tap
   mode's neighbourhood) with one more pole, started at 4 % on either side of it
   (``START_OFFSETS``, ``START_DAMPING``) and at the tap diagram's poles there, the tap mode's pole
   and the other modes' fitted jointly; the most likely fit is kept;
2. the test: twice the log-likelihood the extra pole gains (the nested model without it, the other
   poles held) is chi-square(4) for a pole at a given place; the start grid lets it sit anywhere
   in the neighbourhood, so the false-alarm level ``FALSE_ALARM`` is shared among its resolution
   cells (:func:`whirlrig.analysis.whittle.neighbourhood_lr_limit`, as for any ambient pole);
3. a pole past the limit, moved from its start by the scoring (a fit no step improves is held
   there by the constraints - both such poles of the development records were skirt-fillers) and
   on a peak twice its background (``MIN_PEAK_RATIO``), is reported when the record determines it as for any ambient mode
   around a tap (:func:`whirlrig.analysis.tap_and_ambient._determined_elsewhere`: on a peak of its
   own, its damping at least twice its std, or the tap diagram holds it, dropped for its std); its
   shape (and so its whirl tag) is the tap window's least-squares amplitude at its pole, the other
   modes' poles fixed: a tap excites every mode, and the shape is what it measured.

The estimate and its std are the ambient stretch's (the Fisher information of the joint fit): the
tap window does not determine this mode.
"""

from __future__ import annotations

import math

import numpy as np

from .ambient import line_like
from .free_response import crop
from .modes import Mode, undamped_looking, whirl_fields
from .refine import fixed_pole_amplitudes
from .second_pole import start_pole
from .whittle import fit_ambient_mode, neighbourhood_lr_limit

__all__ = ["hidden_neighbours"]

#: relative offsets of the second pole's starts from the tap mode's frequency
START_OFFSETS = (-0.04, 0.04)
#: damping ratios of the starts (the rig's backward modes: 0.2-1.5 %)
START_DAMPING = (0.008,)
#: false-alarm probability of one tap mode's search
FALSE_ALARM = 1e-3
#: the fitted pole's peak over the background (the other modes' skirts included) at its frequency:
#: a mode stands on a peak of its own; a pole the likelihood puts under a broad mode's skirt to
#: follow its curvature does not (DEV5 coloured_forcing 5015: a pole at 4.149 Hz under a 2.7 %
#: forward mode, 0.11 of the background there, likelihood ratio 64 against a limit of 27; DEV
#: coloured_forcing 1001: 3.890 Hz beside a 2.1 % forward mode, 1.12 of it, ratio 48 against 30;
#: the close neighbours of DEV7 close_modes 7008, 7027, 7028 at 4.1, 10 and 248)
MIN_PEAK_RATIO = 2.0
#: the neighbour searched within this relative distance of a tap mode
SEARCH_REL = 0.1


def _best_second_pole(pa, m, others, tap_poles):
    """Step 1: the most likely fit of one more pole near tap mode ``m`` (None if no fit)."""
    base = fit_ambient_mode(pa.y, pa.fs_hz, m.lam, m.shape, others=others)   # its neighbourhood: the fitted peak's
    if base is None:
        return None
    starts = [start_pole(m.frequency_hz * (1 + r), z) for r in START_OFFSETS for z in START_DAMPING]
    starts += [start_pole(r["frequency_hz"], min(max(r["damping_ratio"], 0.003), 0.03)) for r in tap_poles
               if 0.02 < abs(r["frequency_hz"] / m.frequency_hz - 1) < SEARCH_REL]
    best = None
    for lam in starts:
        fit = fit_ambient_mode(pa.y, pa.fs_hz, lam, m.shape, others=[base.lam, *others], window_pole=base.lam)
        if fit is not None and (best is None or fit.nll < best.nll):
            best = fit
    return best


def hidden_neighbours(p, pa, window, modes, names, rotation, damping_limits, tap_poles, determined, diag) -> list[Mode]:
    """The close neighbours of the tap ``modes`` the ambient residual ``pa`` holds (module docstring).

    ``p`` and ``window``: the prepared record and the tap window (the neighbour's shape);
    ``tap_poles``: the tap fit's rejected candidates; ``determined(mode, modes, tap_poles)``: the
    rule an ambient mode around a tap is reported by."""
    T = pa.y.shape[1] / pa.fs_hz
    lo, hi = damping_limits
    pw = crop(p, window)
    out, tests = [], []
    for m in modes:
        others = [o.lam for o in modes if o is not m]
        fit = _best_second_pole(pa, m, others, tap_poles)
        if fit is None:
            continue
        f, z = fit.lam.imag / (2 * math.pi), -fit.lam.real / abs(fit.lam)
        test = dict(near_hz=m.frequency_hz, frequency_hz=f, damping_ratio=z, damping_ratio_std=fit.std.damping_ratio_std,
                    likelihood_ratio=fit.likelihood_ratio, limit=neighbourhood_lr_limit(fit.lam, fit.centre, T, FALSE_ALARM),
                    n_iter=fit.n_iter, converged=fit.converged, peak_ratio=fit.peak_ratio)
        tests.append(test)
        if not (fit.likelihood_ratio >= test["limit"] and fit.peak_ratio >= MIN_PEAK_RATIO and fit.n_iter >= 2
                and abs(f / m.frequency_hz - 1) < SEARCH_REL and lo <= z <= hi):
            continue
        lams = np.array([o.lam for o in modes] + [fit.lam])
        shape = fixed_pole_amplitudes(pw.t_s - pw.t_s[0], pw.y, lams, True)[0][-1]
        whirl, ph, rr = whirl_fields(shape, names, rotation)
        new = Mode(float(f), float(z), tuple(complex(x) for x in shape), tuple(names), whirl,
                   "whittle (close neighbour, around the tap)", float(fit.std.frequency_std_hz),
                   float(fit.std.damping_ratio_std), None, ph, rr)
        # an undamped-looking neighbour is tested as a stationary line, the tap mode's peak in its
        # background (ambient.line_like): a line beside a mode fills the second pole as well as a mode
        # does (DEV2 rotor_lines_drift 2020: the 1.708 Hz line 0.08 Hz above the 1.63 Hz backward mode,
        # likelihood ratio 100 against 30, reported at 0.38 +- 0.21 %; Q = 6.5 against 24.9). Not the
        # weak-line rule: on a 120 s record's three segments it took DEV7 close_modes 7028's 0.85 %
        # neighbour (Q = 8.8 against 12.2, 5.2 times its background) for a line
        if all(abs(new.frequency_hz - o.frequency_hz) > 3 * new.frequency_std_hz for o in out) \
                and determined(new, modes, tap_poles) \
                and not (undamped_looking(new) and line_like(pa, new, [o.frequency_hz for o in modes], diag, weak=False)):
            test["reported"] = True
            out.append(new)
    diag["close_neighbour_tests"] = tests
    return out
