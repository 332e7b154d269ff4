"""Limit cycles in a free-response window: a growth that stops at a constant amplitude.

A mode beyond its flutter speed grows until something nonlinear limits it (the structure's stops,
friction, large-amplitude damping; in the digital twin the soft amplitude limit of
:mod:`whirlrig.drivers.sim.whirl`). The window then holds a growth phase and a plateau, a limit-cycle
oscillation (LCO) of nearly constant amplitude. One linear fit of the whole window averages the two:
it reports a damping near zero with a small std. In the V_crit coverage study's last steps that
estimate was 5-18 std from the true (small-amplitude) damping, which is what V_crit is about and
what the growth phase alone holds.

Detection (:func:`find_limit_cycle`), on the mode's band envelope (the Hilbert envelope of each
channel band-passed to +-15 % around the mode, channels in quadrature, smoothed over two periods):

1. **Plateau.** The envelope stays within +-``PLATEAU_TOL`` of its median over the window's last
   third, from some time ``t_p`` to the end, for at least ``MIN_PLATEAU_CYCLES`` periods and a
   quarter of the window.
2. **Growth into it.** Before ``t_p`` the envelope rose into the plateau from below ``RISE`` of it
   (its minimum after the first two periods, where the other modes' tap response still decays).
3. **Growth phase.** The fit of the small-amplitude damping uses the window up to the time the
   envelope first reaches ``GROWTH_END`` of the plateau. Decision: the damping of a limited mode
   rises with amplitude (a plateau is stable only if the growth rate falls through zero there), so
   the lower the amplitudes the fit sees, the nearer it is to the linear damping; 0.8 keeps the
   growth phase long enough to fit (the twin is exactly linear below 0.89-0.96 of its plateau;
   with a cubic damping sigma(a) = sigma_0 (1 - (a / a*)^2) the growth rate at 0.8 a* is still
   36 % of sigma_0, so the estimate then errs towards zero, the safe side for V_crit's lower end).

Whether the record holds a limit cycle at all is decided by the fits, not by the envelope alone
(:func:`whirlrig.analysis.identify.identify`): the growth phase's damping must be significantly
negative and significantly below the whole window's. A stationary random response of a lightly
damped mode can rise and level off by chance; its two fits then agree within their std.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal as _sig

__all__ = ["LimitCycle", "find_limit_cycle", "PLATEAU_TOL", "RISE", "GROWTH_END", "MIN_PLATEAU_CYCLES",
           "MIN_GROWTH_CYCLES"]

#: the plateau's envelope stays within this fraction of its level
PLATEAU_TOL = 0.15
#: the envelope rose into the plateau from below this fraction of it
RISE = 0.8
#: the growth phase fitted for the small-amplitude damping ends at this fraction of the plateau
GROWTH_END = 0.8
#: the plateau lasts at least this many periods (and a quarter of the window)
MIN_PLATEAU_CYCLES = 10.0
#: the growth phase lasts at least this many periods, or it cannot be fitted
MIN_GROWTH_CYCLES = 4.0


@dataclass(frozen=True)
class LimitCycle:
    """A growth into a constant-amplitude oscillation at ``frequency_hz`` (times from the record's clock).

    ``amplitude`` is the plateau's envelope level (channel units, channels in quadrature),
    ``plateau_start_s`` when the envelope last entered the plateau band, ``growth_end_s`` when it
    first reached ``GROWTH_END`` of it (the end of the window for the small-amplitude fit), and
    ``rise`` the ratio of the plateau to the envelope's minimum in the growth phase.
    """

    frequency_hz: float
    amplitude: float
    plateau_start_s: float
    growth_end_s: float
    rise: float

    def to_dict(self) -> dict:
        return dict(frequency_hz=self.frequency_hz, amplitude=self.amplitude, plateau_start_s=self.plateau_start_s,
                    growth_end_s=self.growth_end_s, rise=self.rise)


def band_envelope(y: np.ndarray, fs_hz: float, f_hz: float) -> np.ndarray:
    """The envelope of ``y`` (channels x samples) in +-15 % around ``f_hz``, channels in quadrature,
    smoothed over two periods."""
    lo, hi = 0.85 * f_hz, min(1.15 * f_hz, 0.45 * fs_hz)
    sos = _sig.butter(4, [lo, hi], btype="bandpass", fs=fs_hz, output="sos")
    y = np.atleast_2d(y)
    pad = min(y.shape[-1] - 1, int(np.ceil(2.0 * fs_hz / (hi - lo))))   # two of the band's time constants
    x = _sig.sosfiltfilt(sos, y, axis=-1, padlen=pad)
    e = np.sqrt(np.sum(np.abs(_sig.hilbert(x, axis=-1)) ** 2, axis=0))
    n = max(1, int(round(2.0 * fs_hz / f_hz)))
    w = np.ones(n)
    return np.convolve(e, w, mode="same") / np.convolve(np.ones_like(e), w, mode="same")


def find_limit_cycle(t_s: np.ndarray, y: np.ndarray, fs_hz: float, f_hz: float) -> LimitCycle | None:
    """The limit cycle of the mode at ``f_hz`` in the window ``t_s``/``y`` (module docstring), or None."""
    t = np.asarray(t_s, float)
    period = 1.0 / f_hz
    edge = int(np.ceil(2 * period * fs_hz))            # the filters' and the smoothing's edge effect
    if t.size < 4 * edge + 8:
        return None
    e = band_envelope(y, fs_hz, f_hz)[edge:-edge]
    te = t[edge:-edge]
    level = float(np.median(e[-max(1, e.size // 3):]))
    if not level > 0:
        return None
    outside = np.flatnonzero(np.abs(e / level - 1.0) > PLATEAU_TOL)
    i_p = 0 if outside.size == 0 else int(outside[-1]) + 1
    plateau_s = float(te[-1] - te[i_p]) if i_p < te.size else 0.0
    if plateau_s < max(MIN_PLATEAU_CYCLES * period, 0.25 * float(t[-1] - t[0])) or i_p == 0:
        return None
    head = e[:i_p]
    lowest = float(head.min())
    if lowest > RISE * level:
        return None
    i_low = int(np.argmin(head))
    reached = np.flatnonzero(e[i_low:] >= GROWTH_END * level)
    i_end = i_low + int(reached[0]) if reached.size else i_p
    growth_end = float(te[i_end])
    if growth_end - float(t[0]) < MIN_GROWTH_CYCLES * period:
        return None
    return LimitCycle(float(f_hz), level, float(te[i_p]), growth_end, level / lowest)
