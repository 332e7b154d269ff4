"""The strongly damped modes of a tapped or released record that grows: fitted on the window's head.

A free decay whose backward mode grows (-0.2 to -1 %) is windowed for that growth
(:mod:`whirlrig.analysis.decay_detect`, kind ``"growth"``): 30-120 s from the tap or release,
over which the growing mode rises 20-150 fold. The white floor is fixed against the record's end,
and the forward mode (3.3-4.6 Hz at 2-6 %) has decayed by e^-1 after 1/(zeta w) = 0.6-2.5 s:
its free response is a few seconds of the window's first per cent of energy. The window's
stabilization diagram (:mod:`whirlrig.analysis.free_response`) is built for the whole window and
does not hold it (CONFIRM13 low_negative_damping 20000001, 4.575 Hz at 5.34 %, and 20000010, 4.537 Hz
at 5.02 %; DEV11 11027, 3.916 Hz at 4.40 %: no candidate within 3 % of them; an ERA of the first
6 s alone, with or without the growing mode subtracted, neither: the free response is ~3-4 times
the noise there, below what its stabilization needs).

What determines it is the window's head: the growing mode's free response plus the forward mode's
(thesis: the response after a tap is the sum of the modal free responses). Here that head, a few
forward time constants long (``HEAD_S``), is fitted by least squares (variable projection,
:func:`whirlrig.analysis.refine.fit_damped_sinusoids`) with the window's modes as starting poles and
one more at the head residual's periodogram peak away from them. The added pole is kept only if it
is what the issue counts as determined (damping above ``DETERMINED`` times its std: the scoring's
Cramer-Rao criterion, a quarter), detected (the growing record's damped threshold,
``GROWTH_DAMPED_SNR`` of ``min_energy_snr``, :mod:`whirlrig.analysis.free_path`), its own mode
(more than 3 % from every mode of the window), and if the head fit reproduces the window's modes
(within 1 % in frequency: a head fit that moved them modelled something else). The window's modes
are reported as they were: the growing mode's estimate and std (the interlock's) are the long
window's, not the head's.

Only on a white residual: under turbulence (a growing ambient record: CONFIRM13 20000000, DEV11 11013)
the forward mode is a stationary response, not a free one that decays from the head, and a pole
fitted to the head's turbulence response is no estimate of it (a 4.51 Hz pole at 0.55 +- 0.13 % in
11013's head, its forward mode at 4.76 %): that is the stationary-mode step's
(:func:`whirlrig.analysis.tap_and_ambient.with_stationary_modes`).
"""

from __future__ import annotations

import math

import numpy as np

from .free_response import crop
from .modes import Mode, whirl_fields
from .refine import fit_damped_sinusoids, fixed_pole_amplitudes

__all__ = ["with_head_free_response", "HEAD_S", "DETERMINED"]

#: length of the head fitted [s]: 2.4 time constants of the slowest forward mode of the class (3.3 Hz
#: at 2 %, 1/(zeta w) = 2.4 s), 10 of the fastest (4.6 Hz at 5.5 %); at most half the window
HEAD_S = 6.0
#: a head pole is kept if its damping is above this many std (the issue's required mode: bound under
#: a quarter of its damping)
DETERMINED = 4.0
#: the head pole starts at the head residual's periodogram peak this far [-] from every mode
AWAY = 0.03
#: Legendre drift terms over the head (a constant, a slope, a curvature: the preparation's filters'
#: settling and the offset over 6 s)
HEAD_DRIFT = 3


#: the head starts this long [s] after the response first reaches half its early peak (a tap's pulse,
#: 5-20 ms, and the preparation's filters' step response)
SETTLE_S = 0.05
#: before a tap the response stays below this fraction of its early peak [-]
QUIET = 0.3
#: ... searched over the window's first seconds [s] (a tap or release in the window's first 0.5 s)
EARLY_S = 1.5


def _after_tap(p, window) -> float:
    """The head's start: the window's, or just after a tap in its first ``EARLY_S`` the detection did
    not place (its envelope rise within the first second). Before a tap nothing moves (a free decay
    has no forcing), and a damped sinusoid started there models a response that is not yet there:
    DEV11 low_negative_damping 11027, tapped at 0.257 s, its window from 0.0 s: the head fit from 0.0 s
    gave the 3.92 Hz forward mode a backward shape (whirl phase +45 deg), from 0.3 s -74 deg."""
    t0 = float(window[0])
    # the first 0.05 s are left out: the filters' start transient (as the detection's rise test,
    # :mod:`whirlrig.analysis.decay_detect`); 11027's first sample is 0.68 of the early peak
    sel = (p.t_s >= t0 + SETTLE_S) & (p.t_s <= min(float(window[1]), t0 + EARLY_S))
    if np.count_nonzero(sel) < 4:
        return t0
    a = np.linalg.norm(p.y[:, sel], axis=0)
    i = int(np.flatnonzero(a >= 0.5 * a.max())[0])
    # a tap is a rise out of quiet (11027: 0.10-0.23 of the peak until 0.1 s before it); a window that starts on
    # the free response already (after a tap the detection placed) is left where it starts
    # (the 0.1 s before the crossing are the tap's rise, spread by the decimation filter: 0.46 there)
    ts = p.t_s[sel]
    pre = ts < ts[i] - 0.1
    quiet = bool(np.any(pre)) and float(a[pre].max()) < QUIET * float(a.max())
    return float(ts[i]) + SETTLE_S if quiet else t0


def with_head_free_response(p, window, modes, opts, damped_snr, diag) -> list[Mode]:
    """``modes`` and a strongly damped mode the window's head determines that they do not hold
    (module docstring); ``diag["head_fit"]`` records the test."""
    if not modes:
        return list(modes)
    lo_w, hi_w = _after_tap(p, window), float(window[1])
    head = (lo_w, min(hi_w, lo_w + min(HEAD_S, 0.5 * (hi_w - lo_w))))
    ph = crop(p, head)
    tt = ph.t_s - ph.t_s[0]
    if tt.size < 32:
        return list(modes)
    lams = np.array([m.lam for m in modes])
    _amps, coef, B = fixed_pole_amplitudes(tt, ph.y, lams, HEAD_DRIFT)
    r = ph.y - (B @ coef).T
    n = 8 * r.shape[1]
    F = np.fft.rfftfreq(n, 1.0 / ph.fs_hz)
    S = np.sum(np.abs(np.fft.rfft(r, n, axis=1)) ** 2, axis=0)
    band = p.band_hz
    # the start above the window's lowest mode: the strongly damped mode a growing record's window
    # loses is the forward one, above the growing backward mode (the gyroscopic split); below it the
    # head residual's peak is the drift's (CONFIRM13 20000084: 0.69 Hz, the 3.77 Hz mode at 5.7 % lost)
    sel = (F > max(band[0], min(m.frequency_hz for m in modes))) & (F < band[1])
    for m in modes:
        sel &= np.abs(F / m.frequency_hz - 1) > AWAY
    if not np.any(sel):
        return list(modes)
    f0 = float(F[sel][np.argmax(S[sel])])
    w0 = 2 * math.pi * f0
    try:
        fit = fit_damped_sinusoids(ph.t_s, ph.y, list(lams) + [complex(-0.03 * w0, w0)], offset=HEAD_DRIFT,
                                   band_hz=band)
    except (ValueError, np.linalg.LinAlgError):
        return list(modes)
    lam = complex(fit.lambdas[-1])
    f = abs(lam) / (2 * math.pi)
    z = -lam.real / abs(lam)
    sd = fit.std[-1]
    snr = float(fit.energy_snr[-1])
    moved = max(abs(abs(a) / abs(b) - 1) for a, b in zip(fit.lambdas[:-1], lams))
    test = dict(head_s=list(head), start_hz=f0, frequency_hz=f, damping_ratio=z,
                damping_ratio_std=float(sd.damping_ratio_std), energy_snr=snr, window_modes_moved=float(moved))
    lo, hi = opts["damping_limits"]
    why = None
    if not fit.success:
        why = "fit did not converge"
    elif moved > 0.01:
        why = f"the head fit moved the window's modes by {100 * moved:.1f} % (> 1 %)"
    elif not (band[0] < f < band[1]) or not (lo <= z <= hi):
        why = "outside the band or the damping limits"
    elif any(abs(f / m.frequency_hz - 1) <= AWAY for m in modes):
        why = "within 3 % of a mode of the window"
    elif z <= DETERMINED * sd.damping_ratio_std:
        why = f"damping not determined ({100 * z:.2f} +- {100 * sd.damping_ratio_std:.2f} %)"
    elif snr < damped_snr:
        why = f"detection statistic {snr:.0f} < {damped_snr:g}"
    test["kept"] = why is None
    if why is not None:
        test["reason"] = why
    diag["head_fit"] = test
    if why is not None:
        return list(modes)
    shape = np.asarray(fit.amplitudes[-1])
    whirl, phase, ratio = whirl_fields(shape, opts["names"], opts["rotation"])
    return list(modes) + [Mode(float(f), float(z), tuple(complex(x) for x in shape), tuple(opts["names"]), whirl,
                               "era-head", float(sd.frequency_std_hz), float(sd.damping_ratio_std), None, phase,
                               ratio)]
