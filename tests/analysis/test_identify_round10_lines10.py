"""Tenth round (lines10): rotor lines with drift.

1. A rotor order whose amplitude may drift (``cos(n phi) P_k(t)``, k <= 2, fitted in and near the band)
   is not orthogonal to a stationary line a few bins of 1 / T away: the least squares lent part of the
   line to the order's envelope, and what was subtracted with the order left the line's segment
   amplitudes scattered. The line failed its stationarity test and was reported as a mode at -0.012 %
   (DEV10 rotor_lines_drift 10073: 4.946 Hz, 8 / T from a drifting 1P at 4.810 Hz). The narrow peaks
   within 20 / T of such an order are fitted with it as constant sinusoids and not subtracted.
2. A line's frequency, which its subtraction needs (an error ``df`` leaves the beat ``~A pi df T``), was
   the angle of the summed steps between neighbouring segments: for a constant amplitude that is the
   first and last segments' phase difference over J - 1. The least-squares linear phase over all kept
   segments has ``sqrt(6 (J - 1) / (J (J + 1)))`` of its std (0.76 at J = 8) (DEV8 rotor_lines_drift
   8019: the 5.32 Hz line 0.020 / T off, its beat reported as a 5.30 Hz mode; DEV10 10008: the 0.825 %
   backward mode read 0.773 % beside two lines 0.0017-0.004 / T off).
"""

from __future__ import annotations

import numpy as np
import pytest
from _near_flutter import identified, misses

from whirlrig.analysis import lines


def _order_beside_a_line(seed: int):
    """A drifting 1P (0.9 %, 40 s period) and a stationary line 8 / T above it over 60 s, white noise."""
    fs, T = 20.0, 60.0
    t = np.arange(int(fs * T)) / fs
    rng = np.random.default_rng(seed)
    rpm = 288.0 * (1 + 0.009 * np.sin(2 * np.pi * t / 40 + rng.uniform(0, 6.3)))
    phi = lines.rotor_angle(t, rpm)
    f_line = 288.0 / 60 + 8 / T
    y = np.vstack([0.3 * np.cos(phi + rng.uniform(0, 6.3)) + np.cos(2 * np.pi * f_line * t + rng.uniform(0, 6.3))
                   for _ in range(2)]) + 0.05 * rng.standard_normal((2, t.size))
    yc, orders = lines.remove_rotor_orders(t, y, fs, rpm, f_range_hz=(0.15, 9.0), amplitude_degree=2)
    assert [o for o, _f in orders] == [1]
    return lines.stationary_line_test(yc, fs, f_line)


def test_a_drifting_order_leaves_the_stationary_line_beside_it_a_line(monkeypatch):
    for seed in range(3):
        res = _order_beside_a_line(seed)
        assert res.is_line and res.statistic < 0.8 * res.threshold, res
    # without the line fitted with the order its statistic was 1.6-5.8 times the threshold
    monkeypatch.setattr(lines, "_protected_columns", lambda *a: [])
    assert not any(_order_beside_a_line(seed).is_line for seed in range(3))


def _frequency_errors(n_seeds: int = 40) -> np.ndarray:
    """The line test's frequency error times T of a unit line in white noise (std 3) over 120 s."""
    fs, T = 20.0, 120.0
    t = np.arange(int(fs * T)) / fs
    out = []
    for seed in range(n_seeds):
        rng = np.random.default_rng(seed)
        f = 3.1 + rng.uniform(-0.05, 0.05)
        y = np.vstack([np.cos(2 * np.pi * f * t + rng.uniform(0, 6.3)) for _ in range(2)])
        y = y + 3.0 * rng.standard_normal((2, t.size))
        res = lines.stationary_line_test(y, fs, f + rng.uniform(-0.2, 0.2) / T)
        assert res.n_segments == 8 and res.is_line
        out.append((res.frequency_hz - f) * T)
    return np.asarray(out)


def test_a_lines_frequency_is_the_least_squares_phase_slope_over_all_segments(monkeypatch):
    rms = float(np.sqrt(np.mean(_frequency_errors() ** 2)))
    monkeypatch.setattr(lines, "_phase_slope", lambda a0, keep, rot0: rot0)     # the summed neighbour steps
    rms_steps = float(np.sqrt(np.mean(_frequency_errors() ** 2)))
    # theory: sqrt(6 (J - 1) / (J (J + 1))) = 0.76 of the steps' std at J = 8 (measured 0.039 vs 0.051)
    assert rms < 0.85 * rms_steps, (rms, rms_steps)


@pytest.mark.parametrize("category, seed", [("rotor_lines_drift", 8019), ("rotor_lines_drift", 10008)])
def test_lines_subtracted_at_their_least_squares_frequency_leave_no_mode(category, seed):
    case, res, s = identified(category, seed)
    assert s.ok, misses(s, res)


def test_the_line_beside_a_drifting_order_is_no_mode():
    """DEV10 rotor_lines_drift 10073: the 4.946 Hz line passes its test; no mode is reported at it (the
    record's 5 % forward mode at 4.19 Hz is read 4.6-4.8 %, at the edge of its 5 % tolerance: not pinned)."""
    case, res, s = identified("rotor_lines_drift", 10073)
    f_line = case.record.lines.other[0][0]
    assert not s.spurious, misses(s, res)
    assert all(abs(m.frequency_hz - f_line) > 0.01 for m in res.modes)
    near = [x for x in res.diagnostics["line_tests"] if abs(x["frequency_hz"] - f_line) < 0.002]
    assert near and near[0]["is_line"], near
