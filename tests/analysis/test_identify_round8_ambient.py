"""Eighth identification round, ambient records: no mode lost, no line taken for a mode.

* A line and a lightly damped mode whose peak is narrower than the resolution are told apart by where
  the excess scatter of the component's segment amplitudes comes from: a line's only from a background
  misjudged at its frequency (``Q`` a few times the threshold whatever its strength), a mode's grows with
  its peak (:func:`whirlrig.analysis.ambient._weak_line`). The bound on ``|sigma| T`` the scatter gives is
  5-90 times low in a tenth of the records: alone it took 0.1 % modes at 2 Hz over 30 s for lines.
* A line found among the modes is subtracted and the record identified again (the mode under it is found:
  :func:`whirlrig.analysis.ambient.ambient_modes`, step 9); an undamped-looking pole that does not diffuse
  and whose damping the record does not determine is no mode (:func:`whirlrig.analysis.ambient._stationary_undetermined`).

Each pinned record and each boundary case fails on main be958c7.
"""

import functools

import pytest

from _near_flutter import identified as _identified
from _near_flutter import misses
from whirlrig.analysis.ambient import _weak_line
from whirlrig.analysis.identify import identify
from whirlrig.analysis.lines import LineTest
from whirlrig.analysis.simulate import Forcing, LinearPylon, simulate

identified = functools.lru_cache(maxsize=2)(_identified)


@pytest.mark.parametrize("category, seed", [
    ("low_negative_damping", 8010),   # the 0.05 % backward mode at 1.857 Hz over 120 s taken for a weak line
    ("rotor_lines_drift", 8013),      # the 5.97 % forward mode at 4.059 Hz under a line at 4.016 Hz, lost
    ("rotor_lines_drift", 7032),      # a 0.15-amplitude line at 1.705 Hz reported at 0.17 +- 0.15 %
])
def test_eighth_round_ambient_records_meet_every_target(category, seed):
    _, res, s = identified(category, seed)
    assert s.ok, misses(s, res)


def test_the_line_under_a_mode_is_subtracted_and_said():
    _, res, _ = identified("rotor_lines_drift", 8013)
    assert any(abs(f - 4.016) < 0.005 for f in res.diagnostics["lines_among_modes_hz"])


def test_the_weak_line_rule_on_both_sides_of_its_boundary():
    """DEV2 rotor_lines_drift 2023's line (Q 1.26 times the threshold at 976 times its background) is a
    line; DEV8 8010's 0.05 % mode (Q 35 times it at 4449 times, the scatter's bound on ``|sigma| T`` 0.079
    against a true 0.70) is not."""
    line = LineTest(3.660, 35.0, 27.738, 27, 976.0, 8, False)
    mode = LineTest(1.857, 967.0, 27.738, 27, 4449.0, 8, False)
    assert _weak_line(line, 2) and not _weak_line(mode, 2)


@pytest.mark.parametrize("seed", [100, 105, 106, 112])
def test_a_tenth_of_a_percent_mode_over_30_s_is_no_line(seed):
    """0.1 % at 2 Hz over 30 s (``|sigma| T`` 0.38) beside a 3 % forward mode, 25-37 dB: the seeds where the
    scatter's bound on ``|sigma| T`` fell to 0.006-0.07 (main rejected each as a weak line); ``Q`` is
    5.4-16 times the threshold, a mode's."""
    rec = simulate(LinearPylon.whirl((2.0, 0.001), (4.0, 0.03)), fs_hz=200, duration_s=30.0, forcing=Forcing(1e-6),
                   snr_db=float(25 + (seed - 100) % 16), seed=seed)
    res = identify(rec.t_s, rec.signals)
    assert any(abs(m.frequency_hz - 2.0) < 0.01 for m in res.modes), res.diagnostics.get("rejected")
