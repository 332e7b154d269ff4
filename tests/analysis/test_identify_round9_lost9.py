"""Ninth round (lost9): lightly damped modes lost outside free decays.

1. A tap at the record's first sample on an ambient response: the event detection sees a record that
   starts decaying onto an ambient level (kind ``"start"``), not a tap inside it, and the ambient
   response after the tap window was not used. The lightly damped backward mode's damping std in the
   short window (12-14 s against its time constant of 14 s) dropped it; the 106-108 s of ambient
   response after the window determine it (``free_path``: ``with_ambient`` for ``"start"`` as for ``"tap"``).
2. An ambient record whose 0.1 % mode's envelope wandered into a "growth" detection: the free-response fit
   rejected every pole, and the stationary modes "under" the growth need a damping of twice its std,
   which a 0.1 % mode over 300 s rarely has (0.103 +- 0.065 %). No free response: the record is ambient.
3. The stationary line test on a record that starts at a tap (the coverage study's windows): the tap's
   broadband impulse in an accelerometer record held 900-1300 times the other segments' reference
   power, and a 0.45 % mode passed for a line. The segment holding a transient is left out.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from _near_flutter import identified, misses

from whirlrig.analysis import lines


@pytest.mark.parametrize("category, seed", [("tap_on_ambient", 9032), ("acceleration", 9068)])
def test_a_tap_at_the_first_sample_uses_the_ambient_response_after_it(category, seed):
    case, res, s = identified(category, seed)
    assert s.ok, misses(s, res)
    assert res.diagnostics["decay_windows"][0]["kind"] == "start"
    backward = [m for m in res.modes if m.whirl == "backward"]
    assert backward and backward[0].method == "ssi (around the tap)"


def test_no_stationary_modes_are_added_under_a_growth_the_fit_does_not_hold():
    from whirlrig.analysis.tap_and_ambient import with_stationary_modes

    diag: dict = {}
    assert with_stationary_modes(None, (0.3, 300.0), [], {}, diag) == []    # identify takes the record as ambient
    assert diag["stationary_modes_added"] == []


@pytest.mark.slow
def test_an_ambient_record_whose_growth_the_fit_does_not_hold_is_ambient():
    # 16 s: the free-response fit of the 300 s "growth" before the ambient path
    case, res, s = identified("low_negative_damping", 9030)
    assert s.ok, misses(s, res)
    assert res.excitation == "ambient" and "events_unsupported" in res.diagnostics
    b = min(res.modes, key=lambda m: abs(m.frequency_hz - 1.845))
    assert abs(b.damping_ratio - 0.00102) < 2 * b.damping_ratio_std


def _tapped(kind: str, seed: int, impulse: float, fs=20.0, T=30.0, f0=2.25, zeta=0.0045, noise=0.3):
    """30 s of a 0.45 % backward mode (a tap's jump, then turbulence: its complex amplitude an
    Ornstein-Uhlenbeck process) or of a constant line, in white noise, with a broadband impulse in
    the first three samples (an accelerometer's feed-through of the tap)."""
    rng = np.random.default_rng(seed)
    n = int(T * fs)
    t = np.arange(n) / fs
    w = 2 * math.pi * f0
    if kind == "mode":
        c = np.empty(n, complex)
        c[0] = 3.0 * (rng.normal() + 1j * rng.normal())
        a = math.exp(-zeta * w / fs)
        s = math.sqrt((1 - a * a) / 2)
        for k in range(1, n):
            c[k] = a * c[k - 1] + s * (rng.normal() + 1j * rng.normal())
    else:
        c = np.full(n, 1.0 + 0.5j)
    z = c * np.exp(1j * w * t)
    y = np.vstack([z.real, z.imag]) + noise * rng.normal(size=(2, n))
    y[:, :3] += impulse * rng.normal(size=(2, 3))
    return y, fs, f0


def test_a_tap_s_impulse_makes_no_mode_a_line_and_leaves_a_line_a_line():
    # before: with the impulse 1 of 10 modes was a line (Q 17 < 21.9) and 6 of 10 lines were not
    # (their mean amplitude under 10 times the inflated background)
    mode = [lines.stationary_line_test(*_tapped("mode", k, 50.0)) for k in range(10)]
    assert not any(r.is_line for r in mode)
    assert min(r.statistic / r.threshold for r in mode) > 4
    assert all(r.n_segments == 5 for r in mode)          # the tap's segment left out
    line = [lines.stationary_line_test(*_tapped("line", k, 50.0)) for k in range(10)]
    assert sum(r.is_line for r in line) >= 9
    quiet = [lines.stationary_line_test(*_tapped("line", k, 0.0)) for k in range(10)]
    assert all(r.is_line and r.n_segments == 6 for r in quiet)   # no transient: every segment kept


def test_a_free_decay_s_head_is_no_transient_to_leave_out():
    # DEV8 rotor_lines_drift 8027: the released 1.34 % mode's head raised the references of the 1.452 Hz
    # line's first segment 12.5 times on its side only; left out, the line failed (Q 25.1 against 24.9)
    case, res, s = identified("rotor_lines_drift", 8027)
    assert s.ok, misses(s, res)
    prep = [x for x in res.diagnostics["line_tests"] if "where" not in x and abs(x["frequency_hz"] - 1.452) < 0.01]
    assert prep and prep[0]["is_line"] and prep[0]["n_segments"] == 8
