"""Eleventh identification round (close11): two close modes on one ambient peak.

* The split test of an ambient mode's peak (:mod:`whirlrig.analysis.ambient_split`): DEV11 close_modes
  11011's 0.70 % backward mode at 2.244 Hz, 4.5 % below a 0.38 % planar mode, had no cluster of its own
  and was lost (the planar mode reported at 0.77 %); the likelihood ratio of a second pole on the peak
  is 44 against a limit of 27.
* A split whose two poles the record does not determine is not made (DEV11 close_modes 11037).
* It must not split a single mode: a strongly damped forward mode's peak takes a second pole within its
  own band (DEV11 close_modes 11081), and a single lightly damped one (record_length 11084) gains nothing
  from one.

11011 fails on main ec12c6f (DEV11 development records).
"""

import functools
import math

from _near_flutter import identified as _identified
from _near_flutter import misses
from whirlrig.analysis.ambient_split import resolvable

identified = functools.lru_cache(maxsize=2)(_identified)


def _pole(f, z):
    w = 2 * math.pi * f
    return complex(-z * w, w * math.sqrt(1 - z * z))


def test_a_mode_merged_into_its_neighbours_peak_is_split_off():
    _, res, s = identified("close_modes", 11011)
    assert s.ok, misses(s, res)
    split = [m for m in res.modes if m.method == "ssi+whittle split"]
    assert len(split) == 1 and abs(split[0].frequency_hz - 2.244) < 0.02, misses(s, res)
    assert split[0].whirl == "backward"
    # the neighbour, fitted with it, no longer takes up the spread (0.77 % before, truth 0.38 %)
    planar = min(res.modes, key=lambda m: abs(m.frequency_hz - 2.349))
    assert planar.damping_ratio < 0.005


def test_single_modes_are_not_split():
    for category, seed in (("close_modes", 11081), ("record_length", 11084)):
        _, res, s = identified(category, seed)
        assert not [m for m in res.modes if m.method == "ssi+whittle split"], misses(s, res)
        assert not any(t.get("reported") for t in res.diagnostics["split_tests"])


def test_an_undetermined_split_keeps_the_merged_mode():
    # close_modes 11037: the pair at 2.113 / 2.207 Hz (1.0-1.1 %) merged at 2.230 Hz 1.58 %; its split
    # passes the likelihood-ratio test but comes back as two broad poles (2.9 +- 1.6 %, 3.4 +- 1.5 %),
    # which the line test then took for lines: nothing was left there
    _, res, s = identified("close_modes", 11037)
    assert s.ok, misses(s, res)
    assert any(abs(m.frequency_hz - 2.23) < 0.05 for m in res.modes), misses(s, res)
    assert [t["why_not"] for t in res.diagnostics["split_tests"] if "why_not" in t]


def test_two_poles_within_their_half_power_bands_are_one_peak():
    # 11081's forward mode and the second pole its peak took: 0.036 Hz apart, half-widths 0.14 + 0.19 Hz
    assert not resolvable(_pole(2.931, 0.0486), _pole(2.967, 0.063))
    # 11011's pair: 0.10 Hz apart, half-widths 0.02 + 0.008 Hz
    assert resolvable(_pole(2.248, 0.0095), _pole(2.351, 0.0033))
