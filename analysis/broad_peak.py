"""Where a strongly damped mode's Whittle fit may go from its subspace pole (round 10, heavy10).

The Whittle polish of an ambient cluster (:func:`whirlrig.analysis.ambient._polished`) keeps its fit
only where the fitted frequency stays within 2 % of the cluster's (a fit that wandered farther was
taken to have left for a neighbouring peak, and the subspace pole was reported with the Fisher std
at it). For a strongly damped forward mode that is narrower than the peak itself: its half-power
half-width is ``|sigma| / 2 pi = zeta f`` (2-6 % of ``f`` at 2-6 % damping), and the subspace pole
of such a broad, weakly excited peak is biased by a fraction of that width (SSI assumes white
forcing: under coloured forcing the peak's apparent centre moves with the forcing's slope, and on a
broad peak of few effective degrees of freedom the diagram's pole is noisy). A fit that moved less
than its own fitted half-power half-width, on a clear peak (:func:`whirlrig.analysis.ambient._clear`),
is on the same peak (the other clusters are fitted jointly, so it cannot stand in for them): its
estimate is kept. DEV10 sample_rate 10020 (4.574 Hz 5.2 %: cluster 4.784 Hz 1.9 %, fit 4.657 Hz
3.5 % with a likelihood ratio 286) and coloured_forcing 10095 (4.000 Hz 4.4 %: cluster 3.859 Hz
2.6 %, fit 3.963 Hz 5.1 %, likelihood ratio 481) were reported at the subspace pole, 4-5 % off.
"""

from __future__ import annotations

import math
from typing import Sequence

__all__ = ["within_own_peak"]

#: the fitted peak's half-power half-widths a clear fit may move from the subspace frequencies
HALF_WIDTHS = 1.0


#: ... and by at least this many of its frequency stds (a smaller move is no evidence against the pole)
MIN_STDS = 2.0


def within_own_peak(lam: complex, clear: bool, frequencies_hz: Sequence[float], frequency_std_hz: float) -> bool:
    """The fitted pole ``lam`` [1/s] of a clear peak lies within its own half-power half-width
    (``HALF_WIDTHS`` times ``|Re lam| / 2 pi``) of the span of ``frequencies_hz`` (the cluster's and
    those of the clusters it stands for), and at least ``MIN_STDS`` of its frequency std
    ``frequency_std_hz`` from it: a move within the fit's own noise says nothing against the subspace
    pole, and the 2 % rule stands (DEV9 record_length 9015, 42 s: a 4.0 % cluster at 3.993 Hz fitted at
    3.859 Hz 7.1 % +- 0.119 Hz, 1.1 stds away, for a true 4.136 Hz; DEV10 10020 and 10095 moved 4.3 and
    3.8 stds)."""
    if not clear or not frequencies_hz:
        return False
    f = abs(lam.imag) / (2 * math.pi)
    move = max(min(frequencies_hz) - f, f - max(frequencies_hz), 0.0)
    w = HALF_WIDTHS * abs(lam.real) / (2 * math.pi)
    return MIN_STDS * frequency_std_hz <= move <= w
