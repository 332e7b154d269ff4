"""Several taps in one record (an extended dwell): each tap's window on its own, the estimates combined.

Pins :mod:`whirlrig.analysis.multi_tap`: the inverse-variance combination and its Birge scaling
(closed-form numbers), the matching (frequency and whirl tag, never two modes of one window), and
on a simulated extended dwell under turbulence that both taps are used and the truth is inside
the combined std's reach; a known tap after another keeps its window.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from whirlrig.analysis.decay_detect import find_events
from whirlrig.analysis.identify import identify
from whirlrig.analysis.modes import Mode, modal_response
from whirlrig.analysis.multi_tap import combine_windows, tap_segments
from whirlrig.analysis.simulate import Forcing, LinearPylon, Tap, simulate


def _mode(f, z, zs, whirl="backward", fs=0.002, shape=(1.0, 1j)):
    return Mode(f, z, tuple(complex(x) for x in shape), ("pitch", "yaw"), whirl, "era", fs, zs)


def test_consistent_estimates_combine_by_inverse_variance():
    modes, report = combine_windows([[_mode(2.10, 0.0030, 0.0010)], [_mode(2.101, 0.0032, 0.0010)]])
    (m,) = modes
    assert m.damping_ratio == pytest.approx(0.0031)
    assert m.damping_ratio_std == pytest.approx(0.0010 / math.sqrt(2))      # reduced chi-square 0.02: no scaling
    assert m.method == "era (2 taps)" and report[0]["std_scale"] == 1.0


def test_disagreeing_estimates_get_the_birge_scale():
    # 0.30 and 0.50 % at 0.10 % each: mean 0.40 %, chi-square 2 with 1 dof, std 0.0707 % x sqrt(2) = 0.10 %
    modes, report = combine_windows([[_mode(2.10, 0.0030, 0.0010)], [_mode(2.10, 0.0050, 0.0010)]])
    assert modes[0].damping_ratio == pytest.approx(0.0040)
    assert modes[0].damping_ratio_std == pytest.approx(0.0010)
    assert report[0]["damping_reduced_chi2"] == pytest.approx(2.0)


def test_matching_respects_frequency_whirl_and_window():
    w0 = [_mode(2.10, 0.003, 0.001), _mode(2.12, 0.004, 0.001)]          # two modes of one window: never merged
    w1 = [_mode(2.105, 0.003, 0.002), _mode(2.30, 0.01, 0.002), _mode(2.10, 0.02, 0.01, whirl="forward")]
    modes, _ = combine_windows([w0, w1])
    assert [(round(m.frequency_hz, 2), m.whirl, m.method) for m in modes] == [
        (2.1, "forward", "era"), (2.1, "backward", "era (2 taps)"), (2.12, "backward", "era"), (2.3, "backward", "era")]
    assert modes[1].damping_ratio == pytest.approx(0.003)


def test_a_mode_one_window_holds_is_kept_as_it_is():
    only = _mode(2.09, -0.001, 0.0005)
    modes, _ = combine_windows([[], [only]])
    assert modes == [only]


def test_segments_run_from_tap_to_tap():
    t = np.linspace(0.0, 60.0, 601)
    assert tap_segments(t, [1.0, 31.0]) == [(0.0, 31.0), (31.0, 61.0)]


def dataclass_mode(lam, shape):
    f = lam.imag / (2 * np.pi)
    return Mode(f, -lam.real / abs(lam), tuple(complex(x) for x in shape), ("pitch", "yaw"), "backward", "era",
                1e-3, 1e-4)


@pytest.fixture(scope="module")
def extended_dwell():
    """60 s under white turbulence, tapped at 1 s and 31 s (the procedure's extended dwell; the second
    tap's impulse is in the other sense, so it partly cancels the first's response in yaw)."""
    sysm = LinearPylon.whirl((2.1, 0.003), (4.0, 0.045))
    rec = simulate(sysm, kind="acceleration", fs_hz=200.0, duration_s=60.0, forcing=Forcing(psd=1.0),
                   taps=(Tap(1.0, (30.0, 30.0)), Tap(31.0, (30.0, -30.0))), snr_db=40.0, seed=1)
    return sysm, rec


def test_an_extended_dwell_uses_both_taps(extended_dwell):
    sysm, rec = extended_dwell
    res = identify(rec.t_s, rec.signals, taps_s=[1.0, 31.0])
    st = res.diagnostics["several_taps"]
    assert len(st["windows_s"]) == 2
    back = next(m for m in st["modes"] if m["whirl"] == "backward")
    assert len(back["windows"]) == 2
    for true in sysm.modes():
        got = res.pick(true.whirl)
        assert got is not None
        assert abs(got.damping_ratio - true.damping_ratio) <= 3 * got.damping_ratio_std
    assert res.window_s[0] < 2.0 and res.window_s[1] > 40.0     # from the first window's start to the last's end


def test_a_known_tap_after_another_keeps_its_window():
    """The level before a second known tap is the first tap's response, not ambient: the second tap's
    window is its dwell even where it cancels most of that response (a tap against the motion; such a
    window was dropped, and with it the extended dwell's second tap: coverage variant 2024#4)."""
    fs = 50.0
    t = np.arange(0.0, 60.0, 1 / fs)
    lam = complex(-0.003 * 2 * np.pi * 2.1, 2 * np.pi * 2.1)
    m = dataclass_mode(lam, (1.0, 1j))
    y = modal_response([m], t - 1.0) * (t >= 1.0)
    y = y - 0.8 * modal_response([m], t - 1.0) * (t >= 31.0)         # the second tap takes 80 % of the motion out
    y = y + 1e-4 * np.random.default_rng(0).standard_normal(y.shape)
    ev = find_events(t, y, fs, (0.5, 10.0), 1e-4, kind="displacement", taps_s=[1.0, 31.0])
    assert [round(e.tap_s) for e in ev] == [1, 31]
    assert ev[1].stop_s - ev[1].start_s > 20.0
