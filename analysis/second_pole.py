"""What the two searches for a second pole beside a fitted mode share.

:mod:`whirlrig.analysis.close_neighbour` (around a tap mode, on the ambient residual) and
:mod:`whirlrig.analysis.ambient_split` (on a whole ambient record's peak) both start one more pole
beside a mode's at a given frequency and damping. They cannot import one another
(close_neighbour -> ambient -> ambient_split), so the start's pole is here, in a module both import.
"""

from __future__ import annotations

import math

__all__ = ["start_pole"]


def start_pole(f_hz: float, zeta: float) -> complex:
    """``lambda = -zeta w + i w sqrt(1 - zeta^2)``, ``w = 2 pi f_hz``: a start of the Whittle fit's
    scoring at natural frequency ``f_hz`` and damping ratio ``zeta`` (a start only: which of the
    damped and the natural frequency ``f_hz`` names moves it by ``zeta^2 / 2``, 3e-5 at 0.8 %)."""
    w = 2 * math.pi * f_hz
    return complex(-zeta * w, w * math.sqrt(1 - zeta * zeta))
