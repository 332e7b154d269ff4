"""Lines are never modes: rotor orders from the measured rpm, other lines by the stationarity test.

The boundary of :func:`whirlrig.analysis.lines.stationary_line_test` is pinned on both sides: a
stationary sinusoid is a line, a 0.1 %-damped mode is not (in turbulence over 60 s and 30 s, and
after a release at 0.05 %), and the one case no record can tell - an undamped mode released at
the first sample with no turbulence - is a line, as the module's docstring says.
"""

import numpy as np
import pytest

from whirlrig.analysis.identify import identify
from whirlrig.analysis.lines import remove_rotor_orders, stationary_line_test
from whirlrig.analysis.preprocess import lowpass_decimate
from whirlrig.analysis.simulate import Forcing, LinearPylon, Lines, Tap, simulate


def _decimated(rec):
    y = np.vstack(list(rec.signals.values()))
    y = y - y.mean(axis=1, keepdims=True)
    yd, fsd, _ = lowpass_decimate(y, rec.fs_hz, 10.0)
    return yd, fsd


def _test_at(rec, f0):
    yd, fsd = _decimated(rec)
    return stationary_line_test(yd, fsd, f0)


@pytest.mark.parametrize("zeta, duration_s", [(0.001, 60.0), (0.001, 30.0), (0.0005, 60.0)])
def test_a_lightly_damped_mode_in_turbulence_is_not_a_line(zeta, duration_s):
    rec = simulate(LinearPylon.whirl((2.0, zeta), (3.8, 0.03)), fs_hz=200, duration_s=duration_s,
                   forcing=Forcing(1e-6), snr_db=30, lines=Lines(other=((2.7, 0.3),)), seed=3)
    mode, line = _test_at(rec, 2.0), _test_at(rec, 2.7)
    print(f"zeta {zeta}, {duration_s:g} s: mode Q {mode.statistic:.0f}, line Q {line.statistic:.1f} "
          f"(threshold {mode.threshold:.1f})")
    assert not mode.is_line and mode.statistic > mode.threshold
    assert line.is_line and line.statistic < line.threshold


def test_a_slowly_decaying_release_is_not_a_line_but_an_undamped_one_is():
    """0.05 % over 60 s decays by 32 %: far beyond the noise. At exactly zero damping, released at
    the first sample with no turbulence, the record is a constant sinusoid: the blind spot."""
    out = {}
    for zeta in (0.0005, 0.0):
        rec = simulate(LinearPylon.whirl((2.0, zeta), (3.8, 0.03)), fs_hz=200, duration_s=60,
                       forcing=Forcing(0.0, "none"), taps=[Tap(0.0, (0.01, 0.0), release=True)], snr_db=30, seed=3)
        out[zeta] = _test_at(rec, 2.0)
    assert not out[0.0005].is_line and out[0.0005].statistic > 10 * out[0.0005].threshold
    assert out[0.0].is_line


def test_identify_reports_the_mode_and_not_the_lines():
    rec = simulate(LinearPylon.whirl((2.0, 0.001), (3.8, 0.03)), fs_hz=200, duration_s=120, forcing=Forcing(1e-6),
                   snr_db=30, lines=Lines(other=((2.7, 0.3), (4.4, 0.2))), seed=4)
    res = identify(rec.t_s, rec.signals)
    f = [m.frequency_hz for m in res.modes]
    assert any(abs(x - 2.0) < 0.02 for x in f) and any(abs(x - 3.8) < 0.08 for x in f)
    assert not any(abs(x - 2.7) < 0.02 or abs(x - 4.4) < 0.02 for x in f)
    assert {round(t["frequency_hz"], 2) for t in res.diagnostics["line_tests"] if t["is_line"]} >= {2.7, 4.4}


def test_rotor_orders_of_a_drifting_rotor_speed_are_removed():
    """Low rotor speed (ground test): 1P, 2P, 3P in the band, the rpm drifting 1 %; the tachometer's
    rpm makes them go, the modes stay."""
    rec = simulate(LinearPylon.whirl((2.0, 0.005), (3.8, 0.02)), fs_hz=200, duration_s=120, forcing=Forcing(1e-6),
                   snr_db=30, lines=Lines(rpm=190.0, rpm_drift=0.01, orders=((1, 1.0), (2, 0.6), (3, 0.4))), seed=5)
    y = np.vstack(list(rec.signals.values()))
    y = y - y.mean(axis=1, keepdims=True)
    clean, orders = remove_rotor_orders(rec.t_s, y, rec.fs_hz, rec.rpm, f_range_hz=(0.3, 15.0), amplitude_degree=2)
    assert [o for o, _f in orders] == [1, 2, 3]
    res = identify(rec.t_s, rec.signals, rpm=rec.rpm)
    for o in (1, 2, 3):
        assert not any(abs(m.frequency_hz - o * 190.0 / 60) < 0.03 for m in res.modes)
    assert any(abs(m.frequency_hz - 2.0) < 0.02 for m in res.modes)
