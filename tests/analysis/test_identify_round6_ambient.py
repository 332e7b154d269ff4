"""Sixth identification round, ambient records: no strongly damped mode lost, no spurious pole.

* a broad mode with a removed line on its flank is a mode (the screen drops at a line only a pole as
  narrow as its tolerance: :func:`whirlrig.analysis.identify._screen`);
* a record taken as a free response from its start with a smooth envelope and no tap keeps the
  stationary modes under its dominant near-zero mode (:func:`whirlrig.analysis.tap_and_ambient.with_stationary_modes`);
* a reported ambient mode raises its neighbourhood's likelihood beyond the limit (a growing subspace pole
  on a 2x bump whose fit wandered off is none: :func:`whirlrig.analysis.ambient._unsupported`);
* an undamped-looking ambient component of constant amplitude, significant over the noise but below the
  line removal's 10x, is a weak line; a 0.1 % mode over 300 s is not (:func:`whirlrig.analysis.ambient._weak_line`).

Each pinned record failed on main 217161e (DEV6 and DEV5 development records; the two CONFIRM5 records
were released to development by the lead in the sixth round's brief).
"""

import functools

import numpy as np
import pytest

from _near_flutter import identified as _identified
from _near_flutter import misses
from whirlrig.analysis.ambient import _weak_line
from whirlrig.analysis.lines import stationary_line_test
from whirlrig.analysis.signals import SyntheticMode, ambient

identified = functools.lru_cache(maxsize=2)(_identified)


@pytest.mark.parametrize("category, seed", [
    ("rotor_lines_drift", 6010),      # 4.467 Hz at 5.8 %: dropped for a removed line 0.062 Hz from it
    ("low_negative_damping", 6013),   # 4.326 Hz at 5.7 % under a -0.05 % backward mode (smooth envelope)
    ("close_modes", 5022),            # a spurious 2.615 Hz pole at -3.7 +- 2.6 %
    ("non_circular", 12000005),       # a spurious 3.458 Hz pole at -3.7 +- 2.1 %
    ("rotor_lines_drift", 12000003),  # a 3.828 Hz line at 4.3x its background, reported at 0.005 %
])
def test_sixth_round_ambient_records_meet_every_target(category, seed):
    _, res, s = identified(category, seed)
    assert s.ok, misses(s, res)


def test_an_insignificant_pole_says_why():
    _, res, _ = identified("non_circular", 12000005)
    reasons = [r["reason"] for r in res.diagnostics["rejected"] if abs(r["frequency_hz"] - 3.458) < 0.01]
    assert reasons and "likelihood ratio" in reasons[-1], reasons


def _records(n):
    for seed in range(n):
        rec = ambient((SyntheticMode(2.3, 0.01, "backward"), SyntheticMode(3.8, 0.001, "forward")), fs_hz=25.0,
                      duration_s=300.0, seed=seed, rotor_hz=(), rotor_rel_amplitudes=(), snr_db=30.0)
        yield rec.t_s, np.vstack(list(rec.signals.values()))


def test_a_lightly_damped_mode_is_no_weak_line_and_a_weak_line_is():
    """A 0.1 % mode over 300 s (``sigma T ~ 7``) diffuses between the 37 s segments: Q far above the
    threshold on every seed; a line added at 1.6 Hz at about 4 times its background (where the preparation's
    line removal, which asks 10 times, leaves it) is stationary and significant."""
    for t, y in _records(8):
        mode = stationary_line_test(y, 25.0, 3.8, neighbours=[2.3])
        assert mode.statistic > 10 * mode.threshold and not _weak_line(mode, 2), mode
        unit = np.cos(2 * np.pi * 1.6 * t)
        probe = stationary_line_test(y + np.outer([1.0, 0.0], unit), 25.0, 1.6, neighbours=[2.3])
        line = stationary_line_test(y + np.outer([1.0, 0.0], unit) * np.sqrt(4.0 / probe.power_over_background),
                                    25.0, 1.6, neighbours=[2.3])
        assert not line.is_line and _weak_line(line, 2), line


def test_a_near_zero_mode_diffuses_over_the_record():
    """A 0.05 % mode at 2 Hz over 120 s (``|sigma| T ~ 0.75``, the smallest damping of the set's
    low_negative_damping category) is no line by :func:`_weak_line`."""
    for seed in range(6):
        rec = ambient((SyntheticMode(2.0, 0.0005, "backward"), SyntheticMode(3.8, 0.02, "forward")), fs_hz=25.0,
                      duration_s=120.0, seed=seed, rotor_hz=(), rotor_rel_amplitudes=(), snr_db=30.0)
        res = stationary_line_test(np.vstack(list(rec.signals.values())), 25.0, 2.0, neighbours=[3.8])
        assert not _weak_line(res, 2), res


def test_a_strong_line_a_little_over_the_stationarity_threshold_is_no_mode():
    """DEV2 rotor_lines_drift 2023: the 3.660 Hz line (976 times its background, Q 1.26 times the
    threshold) was reported as a mode at 0.0001 %; it still misses its forward mode's damping (1.7 times
    the tolerance), so only the spurious pole is pinned."""
    _, res, s = identified("rotor_lines_drift", 2023)
    assert not s.spurious, misses(s, res)
