"""Sixth identification round, taps and free decays: detected, no spurious pole.

* a tap in a record's first samples on an ambient response is a free response: its decay is judged,
  and windowed, until the ambient level it settles on (the turbulence response never reaches the
  noise floor); a slow free decay with no ambient response keeps its window to the end;
* a pair of stationary lines closer than the line test's segment resolution beats within each
  segment and passed for two modes: tested on segments an integer number of beat periods long they
  are lines, and a tapped lightly damped mode beside a line is still no line.

Each pinned record failed on main 217161e (DEV5 rotor_lines_drift 5013: the tap at 0.09 s not
detected, the 4.24 Hz mode 1.41 tolerances off; DEV6 rotor_lines_drift 6014: lines at 5.705 and
5.749 Hz reported as modes at -0.0003 %).
"""

import functools

import numpy as np
import pytest

from _near_flutter import identified as _identified
from _near_flutter import misses
from whirlrig.analysis.decay_detect import find_decays
from whirlrig.analysis.line_pairs import line_pair_test
from whirlrig.analysis.lines import stationary_line_test
from whirlrig.analysis.signals import SyntheticMode, free_decay

identified = functools.lru_cache(maxsize=2)(_identified)


def test_a_tap_in_the_first_samples_on_ambient_response_is_detected():
    """DEV5 rotor_lines_drift 5013: a tap 0.09 s into 300 s of ambient response; the envelope falls
    onto the ambient level within 11 s and stays there (on main: no event, the record ambient)."""
    _, res, s = identified("rotor_lines_drift", 5013)
    assert s.ok, misses(s, res)
    (w,) = res.diagnostics["decay_windows"]
    assert w["kind"] == "start" and w["stop_s"] < 20.0, w
    assert res.excitation == "free_decay"


@pytest.mark.parametrize("z, fast_amp, snr_db", [(0.002, 5.0, 30.0), (0.002, 20.0, 50.0), (0.001, 20.0, 30.0)])
def test_a_slow_free_decay_under_a_fast_one_keeps_its_window(z, fast_amp, snr_db):
    """No ambient response: the lightly damped mode's envelope crosses 1.5 times its second half's
    median half-way and falls on, deterministic - no settled level, the window runs to the end."""
    modes = (SyntheticMode(2.0, z, "backward"), SyntheticMode(4.0, 0.03, "forward", fast_amp))
    rec = free_decay(modes, fs_hz=200.0, duration_s=60.0, snr_db=snr_db, seed=0)
    y = np.vstack([rec.signals[k] for k in rec.signals])
    (w,) = find_decays(rec.t_s, y, 200.0, (0.5, 10.0))
    assert w.kind == "start" and w.stop_s > 59.0, w


def _lines_and_mode(fs=25.0, T=120.0, seed=3, mode=None):
    """Two channels: lines at 5.705 and 5.749 Hz (or one line and a tapped ``mode`` (f, zeta) at its
    place) in white noise 30 dB below them."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(T * fs)) / fs
    y = np.zeros((2, t.size))
    for f, a, ph in ((5.749, 1.0, 0.3), (5.705, 0.5, 1.1)):
        if mode is not None and f == 5.705:
            fm, zm = mode
            sig = 2 * np.pi * fm * zm
            on = t >= 30.0
            env = np.where(on, np.exp(-sig * (t - 30.0)), 0.0)
            y += 2 * a * env * np.vstack([np.cos(2 * np.pi * fm * t + ph), np.sin(2 * np.pi * fm * t + ph)])
            continue
        y += a * np.vstack([np.cos(2 * np.pi * f * t + ph), np.sin(2 * np.pi * f * t + ph)])
    return y + 0.03 * rng.standard_normal(y.shape), fs


def test_two_close_lines_beat_in_the_line_test_and_pass_its_pair_version():
    y, fs = _lines_and_mode()
    assert not stationary_line_test(y, fs, 5.705).is_line      # 0.66 bins apart in 15 s segments: the beat
    a, b = line_pair_test(y, fs, 5.705, 5.749)
    assert a.is_line and b.is_line, (a, b)
    assert abs(a.frequency_hz - 5.705) < 2e-3 and abs(b.frequency_hz - 5.749) < 2e-3


@pytest.mark.parametrize("zeta", [0.001, 0.0003])
def test_a_tapped_lightly_damped_mode_beside_a_line_is_no_line(zeta):
    """The mode's amplitude jumps at the tap and decays: far above the threshold. (The line beside it
    takes the mode's leakage, which is no stationary sinusoid, and may fail too: both are then kept,
    as before the pair test.)"""
    y, fs = _lines_and_mode(mode=(5.705, zeta))
    a, _b = line_pair_test(y, fs, 5.705, 5.749)
    assert not a.is_line and a.statistic > 3 * a.threshold, a


def test_a_line_pair_among_the_free_response_poles_is_not_reported():
    """DEV6 rotor_lines_drift 6014 (a tap at 22 s on 120 s of ambient response): the lines at 5.705 and
    5.749 Hz are subtracted, the whirl modes reported alone."""
    _, res, s = identified("rotor_lines_drift", 6014)
    assert s.ok, misses(s, res)
    got = res.diagnostics["residual_lines_hz"]
    assert any(abs(f - 5.7055) < 2e-3 for f in got) and any(abs(f - 5.7492) < 2e-3 for f in got), got


def test_a_near_zero_mode_the_tap_dropped_for_its_std_comes_from_the_ambient_response():
    """CONFIRM6 acceleration 13000010 (seen; the lead's change after that set was looked at): the
    0.211 % backward mode, dropped from the tap window at 0.07 +- 0.064 % (its std too large for its
    damping), is on an ambient peak thousands of times its background: reported from it, 0.15 +- 0.11 %
    (on the code before: not found). A significantly negative ambient damping around a tap is not
    reported so (DEV4 close_modes 4001: -1.71 +- 0.10 % at 2.505 Hz)."""
    _, res, s = identified("acceleration", 13000010)
    assert s.ok, misses(s, res)
    assert res.backward is not None and res.backward.method == "ssi (around the tap)"
    _, res, s = identified("close_modes", 4001)
    assert s.ok, misses(s, res)
    assert all(m.damping_ratio > 0 for m in res.modes)
