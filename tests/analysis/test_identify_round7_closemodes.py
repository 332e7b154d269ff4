"""Seventh identification round, a tap on ambient response beside a close mode: no mode lost, no split.

* a close neighbour of a tap mode that the tap window drops (its damping std too large) and the
  ambient stretch's subspace diagram merges with the tap mode is reported from the ambient stretch
  around the tap: one more pole in the joint Whittle fit, past the likelihood-ratio limit, on a peak
  above its background (:mod:`whirlrig.analysis.close_neighbour`);
* two poles of the tap window that do not resolve two frequencies (closer than twice their frequency
  std and the half-power bandwidth) are one mode (:func:`whirlrig.analysis.free_path._unresolved_splits`),
  a close pair of the structure is two.

Each pinned record failed on main 8e67541 (DEV7 development records).
"""

import functools
import math

import pytest

from _near_flutter import identified as _identified
from _near_flutter import misses
from whirlrig.analysis.free_path import _unresolved_splits
from whirlrig.analysis.modes import Mode

identified = functools.lru_cache(maxsize=2)(_identified)


@pytest.mark.parametrize("category, seed", [
    ("close_modes", 7028),     # 2.447 Hz at 0.85 % lost beside 2.546 Hz at 0.49 % (120 s, tap at 0.46 s)
    ("close_modes", 7027),     # 2.457 Hz at 0.95 % lost beside 2.557 Hz at 0.40 % (300 s, tap at 92 s)
    ("record_length", 7013),   # a spurious 2.470 Hz pole: the 2.471 Hz mode split in two by the tap fit
])
def test_seventh_round_close_mode_records_meet_every_target(category, seed):
    _, res, s = identified(category, seed)
    assert s.ok, misses(s, res)


def test_the_close_neighbour_is_reported_from_the_ambient_stretch_with_its_std():
    case, res, _ = identified("close_modes", 7028)
    near = [m for m in res.modes if m.method.startswith("whittle (close neighbour")]
    assert len(near) == 1
    m = near[0]
    truth = min(case.record.modes, key=lambda t: abs(t.frequency_hz - m.frequency_hz))
    assert abs(m.frequency_hz - truth.frequency_hz) < 0.02 * truth.frequency_hz
    assert m.whirl == truth.whirl == "backward"
    assert 0 < m.damping_ratio_std < m.damping_ratio   # its own (ambient) std, not the tap's
    tests = res.diagnostics["close_neighbour_tests"]
    assert any(t.get("reported") and t["likelihood_ratio"] >= t["limit"] for t in tests)


def _mode(f, z, f_std, amp):
    return Mode(f, z, (complex(amp), complex(0, amp)), ("pitch", "yaw"), "backward", "era", f_std, 0.003)


def test_a_split_of_one_mode_is_one_mode_and_a_close_pair_two():
    diag: dict = {}
    split = _unresolved_splits([_mode(2.4646, 0.0085, 0.0079, 3.6), _mode(2.4597, 0.0049, 0.0097, 1.6)], diag)
    assert [m.frequency_hz for m in split] == [2.4646]
    assert "one mode split by the fit" in diag["rejected"][0]["reason"]
    pair = _unresolved_splits([_mode(2.447, 0.0085, 0.006, 1.0), _mode(2.546, 0.0049, 0.004, 3.0)], {})
    assert len(pair) == 2
    # frequencies within their std but far apart against the bandwidth of lightly damped modes: two
    sharp = _unresolved_splits([_mode(2.40, 0.001, 0.03, 1.0), _mode(2.45, 0.001, 0.03, 3.0)], {})
    assert len(sharp) == 2 and math.isclose(sharp[0].frequency_hz, 2.40)


def test_a_line_beside_a_tap_mode_is_no_close_neighbour():
    """DEV2 rotor_lines_drift 2020: a stationary line at 1.708 Hz, 0.08 Hz above the 1.63 Hz backward mode,
    passed the second-pole test (likelihood ratio 100 against 30) and was reported at 0.38 +- 0.21 %; the
    stationary line test against the mode's peak tells it (Q = 6.5 against 24.9)."""
    _, res, s = identified("rotor_lines_drift", 2020)
    assert s.ok and not s.spurious, misses(s, res)
    assert not any(t.get("reported") for t in res.diagnostics["close_neighbour_tests"])
