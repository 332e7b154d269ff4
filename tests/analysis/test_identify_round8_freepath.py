"""Eighth identification round, the free-response detection: no ambient record taken for a tap, no tap
windowed over the ambient response that follows it.

* a record that decays from its start onto an ambient level is a tap at its start only when its
  head stands :data:`~whirlrig.analysis.decay_detect.TAP_HEAD_OVER_AMBIENT` (4.25) times above the
  rest's median envelope: the issue's weakest tap, 5 times the ambient RMS, gives ~6; a lightly
  damped mode's stationary envelope starts 3.8 times its median in DEV8 sample_rate 8024;
* the ambient stretch such a decay settles on is stationary when its halves' medians agree within
  :data:`~whirlrig.analysis.decay_detect.SETTLED_HALVES` (2): a 0.38 % mode's envelope wanders by
  1.5 between halves of 110 s (DEV8 coloured_forcing 8009, whose tap was windowed over 300 s and its
  mode split in two);
* a line subtracted among a free response's poles is no longer given to the screen when its only
  poles within the screen's reach decay by e^-8 over the window: what a stationary line's
  subtraction leaves is stationary (:func:`whirlrig.analysis.free_path._release_lines_beside_decays`;
  DEV8 rotor_lines_drift 8022, whose 2.032 Hz 0.71 % mode 0.011 Hz from a line was dropped).

Each pinned record failed on main be958c7 (DEV8 development records).
"""

import functools
import types

import numpy as np
import pytest

from _near_flutter import identified as _identified
from _near_flutter import misses
from whirlrig.analysis.decay_detect import find_decays
from whirlrig.analysis.free_path import _release_lines_beside_decays
from whirlrig.analysis.modes import Mode
from whirlrig.analysis.simulate import Forcing, LinearPylon, Tap, simulate

identified = functools.lru_cache(maxsize=3)(_identified)


@pytest.mark.parametrize("category, seed", [
    ("sample_rate", 8024),        # ambient, 75 s: identified as a free decay, the 4.381 Hz 2.73 % mode lost
    ("coloured_forcing", 8009),   # tap at 0.07 s on 300 s of ambient: 1.622 Hz off by 1.16 tolerances, split
    ("rotor_lines_drift", 8022),  # free decay, 120 s: 2.032 Hz at 0.71 % dropped as a 2.020 Hz line's leftover
])
def test_eighth_round_free_response_records_meet_every_target(category, seed):
    _, res, s = identified(category, seed)
    assert s.ok, misses(s, res)


def test_an_ambient_record_that_starts_high_is_no_free_decay():
    _, res, _ = identified("sample_rate", 8024)
    assert res.excitation == "ambient"
    assert not res.diagnostics.get("decay_windows")


def test_a_tap_at_the_start_is_windowed_until_the_ambient_level_it_settles_on():
    _, res, _ = identified("coloured_forcing", 8009)
    assert res.excitation == "free_decay"
    (w,) = res.diagnostics["decay_windows"]
    assert w["kind"] == "start" and 30.0 < w["stop_s"] < 150.0     # not the whole 300 s


def _tap_on_ambient(ratio: float, t_tap: float, seed: int):
    """A tap ``ratio`` times the ambient RMS (its RMS over the 5 s after it), as the evaluation set
    builds one (:func:`whirlrig.analysis.evaluation.make_case`): (t, channels)."""
    sysm = LinearPylon.whirl((2.0, 0.003), (3.8, 0.03))
    amb = simulate(sysm, duration_s=120.0, forcing=Forcing(psd=1e-6), snr_db=30.0, seed=seed)
    tap = simulate(sysm, duration_s=120.0, forcing=Forcing(psd=0.0, spectrum="none"),
                   taps=[Tap(t_tap, (0.01, 0.004))], snr_db=200.0, seed=0)
    i0 = int(t_tap * 200.0)
    tap_rms = np.sqrt(np.mean(tap.clean[:, i0:i0 + 1000] ** 2, axis=1))
    gain = ratio * float(np.sqrt(np.mean(amb.clean**2))) / float(np.sqrt(np.mean(tap_rms**2)))
    return amb.t_s, np.vstack([amb.signals[k] for k in amb.signals]) + gain * tap.clean


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_tap_five_times_the_ambient_level_at_the_start_is_still_detected(seed):
    t, y = _tap_on_ambient(5.0, 0.05, seed)
    events = find_decays(t, y, 200.0, (0.5, 10.0))
    assert len(events) == 1 and events[0].kind in ("start", "tap")
    assert events[0].start_s < 0.5 and events[0].stop_s > 5.0


def _pole(f, z, z_std):
    return Mode(f, z, (1.0 + 0j, 1j), ("pitch", "yaw"), "backward", "era", 0.001, z_std)


def test_a_line_beside_a_decaying_mode_is_released_and_one_beside_a_stationary_pole_kept():
    p = types.SimpleNamespace(t_s=np.linspace(0.0, 120.0, 4001))
    diag = {"residual_lines_hz": [2.0201, 5.1165]}
    decaying = _pole(2.0316, 0.0071, 1e-5)         # sigma T = 10.9 over the 120 s window
    leftover = _pole(5.1183, 0.0011, 1e-4)         # sigma T = 4.4: what a subtraction can leave
    _release_lines_beside_decays(p, (0.0, 120.0), [decaying, leftover], diag)
    assert diag["residual_lines_hz"] == [5.1165]
    assert diag["lines_beside_decaying_modes_hz"] == [2.0201]
    undetermined = {"residual_lines_hz": [2.0201]}   # its damping within 3 std: the line stays
    _release_lines_beside_decays(p, (0.0, 120.0), [_pole(2.0316, 0.0071, 0.003)], undetermined)
    assert undetermined["residual_lines_hz"] == [2.0201]
