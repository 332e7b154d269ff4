"""Where a growing free response stops growing: the end of its linear part (a limit cycle).

A mode above its flutter speed grows as ``e^{sigma t}`` only while the structure is linear: a
real pylon (freeplay, a stiffening bearing, a limiter; the rig's digital twin has a soft amplitude
limit) holds it at a limit cycle. The linear damping is the growth rate of the linear part; a fit
of the exponential over a window that reaches the plateau averages the growth with the plateau's
zero and comes out biased towards zero, with a std that knows nothing of it (the fourth round's
coverage variant 17: a mode growing at -0.57 % identified at -0.13 +- 0.07 % over a 30 s window,
-0.51 +- 0.04 % over its first 12 s, before the plateau).

:func:`linear_end` tests each significantly growing mode of a free-response fit: the mode's
complex amplitude is fitted on consecutive segments of the window (all fitted poles fixed, so the
other modes stay apart), and its log-amplitude against time is fitted by a line and by a hinge
(a line up to ``tau``, a second slope after it). The response saturates when the hinge explains
the log-amplitudes significantly better (an F test at 1e-4 false alarms, the scatter about the
hinge as its noise), the slope after ``tau`` is less than half the slope before, the amplitude
after ``tau`` is a plateau (it changes by less than e^0.25 to the window's end) and it falls short
of the linear part's extrapolation by more than a factor e^0.5 there. (A slower growth after a
faster one is no limit cycle: the forced part of a slowly growing mode under turbulence wanders in
amplitude early in a long record - DEV4 low_negative_damping 4007, -0.05 % over 300 s - before
its free part's growth takes over.)
The linear part ends at ``tau``. Under a linear growth the forced (turbulence) response only
jitters the log-amplitudes: no hinge is found on 150 simulated growing records under turbulence.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from scipy import stats as _stats

from .refine import fixed_pole_amplitudes

__all__ = ["linear_end", "segment_log_amplitudes"]

#: false-alarm probability of the hinge's F test
ALPHA = 1e-4
#: the amplitude at the window's end short of the linear extrapolation by more than e^this
MIN_SHORTFALL = 0.5
#: a plateau changes by less than e^this after the hinge
MAX_PLATEAU_CHANGE = 0.25
#: fewest segments before and after the hinge
MIN_SEGMENTS = 3


def segment_log_amplitudes(t_s: np.ndarray, y: np.ndarray, lambdas: np.ndarray, k: int, seg_s: float
                           ) -> tuple[np.ndarray, np.ndarray]:
    """(segment start times [s], log of pole ``k``'s amplitude norm referred to each start)."""
    edges = np.arange(t_s[0], t_s[-1] - 0.5 * seg_s, seg_s)
    ts, la = [], []
    for e in edges:
        m = (t_s >= e) & (t_s < e + seg_s)
        if np.count_nonzero(m) < 4 * lambdas.size + 4:
            continue
        amps = fixed_pole_amplitudes(t_s[m] - t_s[m][0], y[:, m], lambdas, True)[0]
        a = float(np.linalg.norm(amps[k]))
        if a > 0:
            ts.append(float(t_s[m][0]))
            la.append(math.log(a))
    return np.array(ts), np.array(la)


def _hinge(ts, la):
    """Best hinge (rss, tau, slope before, slope after, intercept) over the segment starts."""
    best = None
    for i in range(MIN_SEGMENTS, ts.size - MIN_SEGMENTS + 1):
        tau = ts[i]
        X = np.column_stack([np.ones_like(ts), np.minimum(ts - tau, 0.0), np.maximum(ts - tau, 0.0)])
        c, *_ = np.linalg.lstsq(X, la, rcond=None)
        rss = float(np.sum((la - X @ c) ** 2))
        if best is None or rss < best[0]:
            best = (rss, float(tau), float(c[1]), float(c[2]), float(c[0]))
    return best


def linear_end(t_s: np.ndarray, y: np.ndarray, lambdas: Sequence[complex], growing: Sequence[int]
               ) -> tuple[float | None, list[dict]]:
    """The time the linear part of the growing poles ``growing`` ends (None: no saturation) and
    the test of each (module docstring). ``lambdas`` are all the poles fitted on the window
    ``t_s``, ``y`` (channels, N)."""
    lam = np.asarray(lambdas, complex)
    ends, tests = [], []
    for k in growing:
        f = lam[k].imag / (2 * math.pi)
        seg = max(2.0, 4.0 / f)
        ts, la = segment_log_amplitudes(t_s, y, lam, k, seg)
        n = ts.size
        if n < 2 * MIN_SEGMENTS:
            continue
        X = np.column_stack([np.ones_like(ts), ts - ts[0]])
        rss1 = float(np.sum((la - X @ np.linalg.lstsq(X, la, rcond=None)[0]) ** 2))
        rss2, tau, s1, s2, c0 = _hinge(ts, la)
        dof = n - 4                               # the hinge's position counts as a parameter
        F = (rss1 - rss2) / max(rss2 / dof, 1e-300) if dof > 0 else 0.0
        p = float(_stats.f.sf(F, 1, dof)) if dof > 0 else 1.0
        shortfall = (s1 - s2) * (ts[-1] - tau)
        plateau = abs(s2) * (ts[-1] - tau) < MAX_PLATEAU_CHANGE
        sat = p < ALPHA and s1 > 0 and s2 < 0.5 * s1 and plateau and shortfall > MIN_SHORTFALL
        tests.append(dict(frequency_hz=float(f), segment_s=seg, n_segments=int(n), f_statistic=float(F), p_value=p,
                          tau_s=tau, slope_before_1_s=s1, slope_after_1_s=s2, shortfall=float(shortfall),
                          saturated=bool(sat)))
        if sat:
            ends.append(tau)
    return (min(ends) if ends else None), tests
