"""Eleventh round (lines11): stationary lines that failed their test and were left in the data.

1. A line 1-2 segment bins from a lightly damped mode 20-30 dB stronger takes the mode's leakage through
   the rectangular window's sidelobes for scatter of its own. Left in, it hid a free decay's start from
   the detection and biased the backward mode's fit (DEV11 rotor_lines_drift 11076: the 1.819 Hz line
   beside the 0.27 % mode at 2.010 Hz, the record identified as ambient and the mode read at 0.144 %;
   11087: the 2.178 Hz line beside the 0.29 % mode at 2.414 Hz, read 0.73 %). Such a peak is tested
   again with segments long enough for the stronger peak to be 3 bins away
   (:func:`whirlrig.analysis.lines._beside_stronger_peaks`), where that peak stands 20 dB above the
   background (two spikes of one broad peak are not a mode and a line: DEV9 acceleration 9023).
2. A strong line's statistic just above the threshold, from a strong changing response a few bins away
   leaking through the rectangular window's 1 / k sidelobes (DEV11 11086: the 5.967 Hz line reported as
   a mode at -0.000 %; DEV10 10092: the 2.594 Hz line beside a tapped 1.49 % mode left in, both modes
   lost). Such a peak is tested again on Hann-weighted segments (1 / k^3 sidelobes, still no leakage of
   the line into the references) (:func:`whirlrig.analysis.lines._hann_retest`).
Both retests only ever turn a failed test into a line: the boundary on the mode's side is pinned below
(and in ``test_lines.py``, ``test_identify_round4_peaks.py``).
"""

from __future__ import annotations

import numpy as np
import pytest
from _near_flutter import identified, misses

from whirlrig.analysis import lines
from whirlrig.analysis.preprocess import lowpass_decimate
from whirlrig.analysis.simulate import Forcing, LinearPylon, Lines, simulate


@pytest.mark.parametrize("category, seed, line_hz", [("rotor_lines_drift", 11076, 1.819),
                                                     ("rotor_lines_drift", 11087, 2.178)])
def test_a_line_beside_a_stronger_mode_is_a_line_and_the_decay_is_found(category, seed, line_hz):
    case, res, s = identified(category, seed)
    assert s.ok, misses(s, res)
    assert res.excitation == "free_decay"                # the decay from the record's start was found
    assert any(t["is_line"] and abs(t["frequency_hz"] - line_hz) < 0.005 and t["n_segments"] < 8
               for t in res.diagnostics["line_tests"])


@pytest.mark.parametrize("category, seed, line_hz", [("rotor_lines_drift", 11086, 5.967),
                                                     ("rotor_lines_drift", 10092, 2.594)])
def test_a_strong_line_beside_a_changing_response_is_a_line(category, seed, line_hz, monkeypatch):
    case, res, s = identified(category, seed)
    assert s.ok, misses(s, res)
    assert any(t["is_line"] and abs(t["frequency_hz"] - line_hz) < 0.005 for t in res.diagnostics["line_tests"])
    # the rectangular test alone leaves it in the data: the record fails
    monkeypatch.setattr(lines, "_hann_retest", lambda y, fs, f0, r, alpha: r)
    _case, res0, s0 = identified(category, seed)
    assert not s0.ok
    assert not any(t["is_line"] and abs(t["frequency_hz"] - line_hz) < 0.005 for t in res0.diagnostics["line_tests"])


def test_a_lightly_damped_mode_is_no_line_on_hann_segments():
    """The Hann retest's side of the boundary: a 0.1 % and a 0.05 % mode in turbulence over 30 s
    (measured on 20 seeds: the smallest statistic 2.3 times the threshold, rectangular 2.3-2.9 times),
    is no line in the preparation either (whose tests run both windows)."""
    for zeta in (0.001, 0.0005):
        for seed in range(3):
            rec = simulate(LinearPylon.whirl((2.0, zeta), (3.8, 0.03)), fs_hz=200, duration_s=30.0,
                           forcing=Forcing(1e-6), snr_db=30, lines=Lines(other=((2.7, 0.3),)), seed=seed)
            y = np.vstack(list(rec.signals.values()))
            yd, fsd, _ = lowpass_decimate(y - y.mean(axis=1, keepdims=True), rec.fs_hz, 10.0)
            mode = lines.stationary_line_test(yd, fsd, 2.0, hann=True)
            assert not mode.is_line and mode.statistic > 2 * mode.threshold, mode
            _y, tests = lines.remove_stationary_lines(yd, fsd, (0.5, 10.0))
            assert not any(t.is_line and abs(t.frequency_hz - 2.0) < 0.02 for t in tests), tests


def test_two_spikes_of_one_broad_peak_are_not_a_mode_and_a_line():
    """DEV9 acceleration 9023: the 0.67 % backward mode's periodogram over 300 s held candidates at 1.756
    and 1.786 Hz, 26 times the background; the weaker one tested with the other as its neighbour (100 s
    segments, the mode's peak in its references) passed as a line and was subtracted (the mode read
    1.34 %). A neighbour must stand 20 dB above the background (``NEIGHBOUR_OVER_BACKGROUND``)."""
    case, res, s = identified("acceleration", 9023)
    assert s.ok, misses(s, res)
    assert not any(t["is_line"] and abs(t["frequency_hz"] - 1.772) < 0.04 for t in res.diagnostics["line_tests"])
