"""Which fitted poles a removed rotor order can have left behind, and which are modes beside it.

The preparation subtracts every rotor order of the measured rotor speed with a slowly varying
complex amplitude (:func:`whirlrig.analysis.lines.remove_rotor_orders`). What the subtraction
leaves is narrow: a drifting rotor speed sweeps order ``o`` over ``o * [rpm_min, rpm_max] / 60``,
a range ``W`` wide, and the leftover's spectrum lies within it. A pole fitted to that leftover
therefore sits in the swept range (widened by the screen's frequency tolerance) and has a
half-power half-bandwidth ``|sigma| / 2 pi`` of ``W / 2`` at most (a swept line's spectrum spans ``W``); the
rule allows ``W / 2`` plus the record's resolution plus 1.5 times the pole's own width std. A mode is as wide as its damping makes it, ``zeta f``: the forward
modes that sat on 1P in DEV7 (rotor_lines_drift 7050, 7064, 7067: 4.6-4.9 % at 3.6-4.2 Hz) are
0.17-0.20 Hz half-wide against ``W / 2`` + resolution = 0.03-0.06 Hz, and were lost when any pole at an
order was dropped. A lightly damped mode on a rotor order (``zeta f`` below that width: below about
1-2 % at 1P on these records) cannot be told from the order's leftover by its width, and is dropped
as before (``diagnostics["rejected"]`` names the order).
"""

from __future__ import annotations

import math

__all__ = ["order_leftover", "frequency_tolerance", "line_leftover"]


def _finite(x) -> float:
    return float(x) if x is not None and math.isfinite(x) else 0.0


def frequency_tolerance(m, record_s: float) -> float:
    """The screen's frequency tolerance of pole ``m`` [Hz]: ``max(3 f_std, 0.3 % f, 2 / T)`` (its own
    uncertainty, the identification's precision, the record's resolution)."""
    return max(3 * _finite(m.frequency_std_hz), 0.003 * m.frequency_hz, 2.0 / max(record_s, 1e-9))


def line_leftover(m, line_hz: float, record_s: float) -> bool:
    """Pole ``m`` can be what a removed stationary line at ``line_hz`` [Hz] left: within the screen's
    tolerance of it and as narrow as that tolerance (half-power half-bandwidth ``|sigma| / 2 pi``;
    a line has no bandwidth)."""
    tol = frequency_tolerance(m, record_s)
    return abs(m.lam.real) / (2 * math.pi) <= tol and abs(m.frequency_hz - line_hz) <= tol


def order_leftover(m, orders, rpm_range, record_s: float) -> int | None:
    """The rotor order whose leftover the pole ``m`` (a :class:`~whirlrig.analysis.modes.Mode`) can be, or None.

    ``orders``: the orders removed (``(order, mean frequency [Hz])`` pairs); ``rpm_range``: the measured
    rotor speed's (min, max) over the data the pole was fitted on [rpm], or None (the mean frequencies
    then); ``record_s``: the record's length (its resolution ``2 / T`` is part of both tolerances).

    In the range: within the screen's tolerance ``max(3 f_std, 0.3 % f, 2 / T)`` of it. As narrow:
    ``|sigma| / 2 pi <= W / 2 + max(0.3 % f, 2 / T) + 1.5 f zeta_std`` (the width's own uncertainty, not the
    frequency's: a broad pole's frequency std is large, DEV7 7067: 0.06 Hz on the 4.9 % forward mode).
    """
    f = m.frequency_hz
    resolution = max(0.003 * f, 2.0 / max(record_s, 1e-9))
    tol = frequency_tolerance(m, record_s)
    half_width_hz = abs(m.lam.real) / (2 * math.pi)
    width_tol = resolution + 1.5 * f * _finite(getattr(m, "damping_std", None))
    for o, f_mean in orders:
        lo, hi = (f_mean, f_mean) if rpm_range is None else (o * rpm_range[0] / 60.0, o * rpm_range[1] / 60.0)
        if lo - tol <= f <= hi + tol and half_width_hz <= (hi - lo) / 2 + width_tol:
            return o
    return None
