"""Seventh identification round, rotor orders: a broad mode on a rotor order is a mode, and lines stay lines.

* a pole is what a removed rotor order left only if it is as narrow as that leftover can be (half the
  range the order swept, plus the record's resolution and 1.5 times the pole's width std): a 5 %
  forward mode sitting on 1P is 0.2 Hz half-wide and is reported (before: any pole at an order was
  dropped, and with it the mode);
* the ambient estimate around a tap does not take the order's leftover for the mode on it;
* the line test in a free-response residual does not see the tap's unsubtracted response between the
  tap and the window's start, and it tests the near-zero poles the fit dropped for their std as well (a
  line left unmodelled biases the modes beside it).

Each pinned record failed on main 8e67541 (DEV7 rotor_lines_drift 7064 and 7067: the forward mode on 1P
not found, and 7067's backward mode 2.7 tolerances low; 7075: lines at 2.540 and 2.600 Hz reported as modes).
"""

import cmath

import pytest

from _near_flutter import identified, misses
from whirlrig.analysis.modes import Mode
from whirlrig.analysis.rotor_orders import order_leftover


def _mode(f_hz, zeta, zeta_std=0.0, f_std=0.0):
    return Mode(frequency_hz=f_hz, damping_ratio=zeta, shape=(1.0, cmath.exp(0.5j)), channels=("pitch_rad", "yaw_rad"),
                whirl="forward", method="era", frequency_std_hz=f_std, damping_ratio_std=zeta_std)


ORDERS = ((1, 3.62), (2, 7.24))
RPM = (216.1, 218.0)          # 1P swept 3.602-3.633 Hz (DEV7 7067's window)


def test_a_narrow_pole_in_the_swept_range_is_the_orders_leftover_a_broad_one_a_mode():
    assert order_leftover(_mode(3.625, 0.0045, 0.001), ORDERS, RPM, 60.0) == 1      # 0.016 Hz half-wide
    assert order_leftover(_mode(7.25, 0.0002), ORDERS, RPM, 60.0) == 2
    assert order_leftover(_mode(3.637, 0.049, 0.005), ORDERS, RPM, 60.0) is None     # 0.18 Hz half-wide
    # the width's own uncertainty: a broad pole whose width is not determined may still be the leftover
    assert order_leftover(_mode(3.637, 0.049, 0.03), ORDERS, RPM, 60.0) == 1
    # outside the swept range (and its tolerance) it is never the order's, however narrow
    assert order_leftover(_mode(3.75, 0.0001), ORDERS, RPM, 60.0) is None
    # no measured range: the mean frequency and the tolerance
    assert order_leftover(_mode(3.625, 0.0001), ORDERS, None, 60.0) == 1
    assert order_leftover(_mode(3.637, 0.049, 0.005), ORDERS, None, 60.0) is None


@pytest.mark.parametrize("seed", [7064, 7067])
def test_a_strongly_damped_forward_mode_on_1p_is_reported(seed):
    """7064: 120 s ambient, the 5.66 % forward mode at 4.124 Hz, 1P at 4.162 Hz; 7067: a 60 s free decay,
    the 5.04 % forward mode at 3.658 Hz on 1P (3.60-3.64 Hz), whose ambient estimate around the tap was
    the order's leftover at 3.626 Hz, 0.45 %."""
    case, res, s = identified("rotor_lines_drift", seed)
    fwd = [m for m in s.modes if m.whirl == "forward"]
    assert fwd and all(m.found and abs(m.error) <= m.tolerance for m in fwd), misses(s, res)
    assert not s.spurious, misses(s, res)


def test_a_close_line_pair_in_a_free_decay_is_no_mode():
    """7075: a tap at 15.6 s, lines at 2.540 and 2.600 Hz; zeroing the tap's unsubtracted 0.2 s before the
    window lets the pair test see two stationary lines."""
    _, res, s = identified("rotor_lines_drift", 7075)
    assert not s.spurious, misses(s, res)
    assert [round(f, 2) for f in res.diagnostics["residual_lines_hz"]] == [2.54, 2.6]


def test_lines_the_free_fit_dropped_are_modelled_and_the_mode_between_them_is_right():
    """7067: lines at 2.179 and 2.887 Hz, fitted at 0.002 +- 0.07 % and 0.02 +- 0.06 % and dropped for their
    std, were left in the record; the 1.22 % backward mode between them came out at 1.05 +- 0.36 %."""
    _, res, s = identified("rotor_lines_drift", 7067)
    assert s.ok, misses(s, res)
    # since the eleventh round the preparation's Hann retest finds the 2.179 Hz line (lines11); either way
    # it is subtracted, by the preparation or among the free fit's poles
    prepared = [t["frequency_hz"] for t in res.diagnostics["line_tests"] if t["is_line"] and "where" not in t]
    assert any(abs(f - 2.179) < 0.005 for f in list(res.diagnostics["residual_lines_hz"]) + prepared)
