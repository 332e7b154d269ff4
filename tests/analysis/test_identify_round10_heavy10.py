"""Tenth identification round (heavy10): the strongly damped forward mode of ambient records.

* A clear fit that moved less than its own half-power half-width from its cluster is on the same
  peak (:mod:`whirlrig.analysis.broad_peak`): the subspace pole of a strongly damped mode is biased by a
  fraction of that width, and the fit used to be dropped beyond 2 % (DEV10 sample_rate 10020: 4.574 Hz
  5.18 % reported at the cluster's 4.784 Hz 1.94 %; coloured_forcing 10095: 4.000 Hz 4.44 % at 3.859 Hz).
* A cluster whose fit wandered off and that is reported at its own pole is tested as a split of its
  neighbour's peak like the others (:func:`whirlrig.analysis.ambient._split_peak`; it was exempt): DEV10
  tap_on_ambient 10069's lightly damped pole on the skirt of the broad forward peak stayed beside it.

Each pinned record fails on main 296cf32 (DEV10 development records).
"""

import functools
import math

import pytest

from _near_flutter import identified as _identified
from _near_flutter import misses
from whirlrig.analysis.broad_peak import within_own_peak

identified = functools.lru_cache(maxsize=2)(_identified)


@pytest.mark.parametrize("category, seed", [
    ("coloured_forcing", 10095),   # low-pass 3.7 Hz: forward 4.000 Hz 4.44 % reported at the cluster's 3.859 Hz
    ("sample_rate", 10020),        # 500 Hz, 120 s: forward 4.574 Hz 5.18 % reported at the cluster's 4.784 Hz
    ("tap_on_ambient", 10069),     # a spurious 4.326 Hz 1.26 % beside the 5.70 % forward mode, read 4.68 %
])
def test_tenth_round_damped_forward_modes_meet_every_target(category, seed):
    _, res, s = identified(category, seed)
    assert s.ok, misses(s, res)


def _pole(f, z):
    w = 2 * math.pi * f
    return complex(-z * w, w * math.sqrt(1 - z * z))


def test_a_clear_fit_may_move_within_its_own_half_width_only():
    lam = _pole(4.657, 0.035)          # half-power half-width 0.163 Hz
    assert within_own_peak(lam, True, [4.784], 0.030)      # 0.127 Hz, 4.3 stds: the same peak (sample_rate 10020)
    assert not within_own_peak(lam, True, [4.85], 0.030)   # 0.193 Hz: beyond its own width
    assert not within_own_peak(lam, False, [4.784], 0.030)  # a peak that is not clear stays at 2 %
    assert not within_own_peak(lam, True, [4.784], 0.119)  # 1.1 stds (DEV9 record_length 9015): no evidence
