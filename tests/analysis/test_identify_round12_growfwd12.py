"""Twelfth identification round (growfwd12): the forward mode of a tapped or released record that grows.

A free decay whose backward mode grows is windowed for the growth (30-120 s); the strongly damped
forward mode's free response lasts a few seconds after the tap or release and the window's
stabilization diagram does not hold it. The window's head, from just after the tap, is fitted with
the window's modes and one more pole (:mod:`whirlrig.analysis.growth_head`); that pole is kept if
its damping is determined (above 4 std), detected, and 3 % from the window's modes. The growing
mode's estimate is the window's, unchanged. Under turbulence (a growing ambient record) the forward
mode is a stationary response and the head is not fitted.

The two records of the first test fail on main c179a34 (no forward mode reported); the other tests are
guards that hold there too.
"""

import functools

import numpy as np
import pytest

from _near_flutter import identified as _identified
from _near_flutter import misses
from whirlrig.analysis.growth_head import _after_tap

identified = functools.lru_cache(maxsize=2)(_identified)


@pytest.mark.parametrize("seed", [
    11027,      # DEV11: 3.916 Hz at 4.40 %, tapped at 0.257 s, window from 0.0 s; backward -1.0 %
    20000010,   # CONFIRM13 (seen): 4.537 Hz at 5.02 %, backward -0.50 %
])
def test_twelfth_round_forward_mode_from_the_growth_windows_head(seed):
    _, res, s = identified("low_negative_damping", seed)
    assert s.ok, misses(s, res)
    head = res.diagnostics["head_fit"]
    assert head["kept"] and head["damping_ratio"] > 4 * head["damping_ratio_std"]
    fwd = [m for m in res.modes if m.method == "era-head"]
    assert len(fwd) == 1 and fwd[0].whirl == "forward"
    # the growing mode is the window's fit, not the head's
    grow = min(res.modes, key=lambda m: m.damping_ratio)
    assert grow.method == "era" and grow.damping_ratio < 0


def test_twelfth_round_no_head_fit_under_turbulence():
    # DEV11 11013: a growing ambient record, its 4.51 Hz forward mode a stationary response; a head
    # pole there is the turbulence response's (4.51 Hz at 0.55 %), not the 4.76 % mode
    _, res, _s = identified("low_negative_damping", 11013)
    assert "head_fit" not in res.diagnostics
    assert not any(m.method == "era-head" for m in res.modes)


def test_twelfth_round_head_starts_after_a_tap_out_of_quiet():
    class P:
        pass
    p = P()
    p.t_s = np.arange(0, 10, 0.03)
    tap = 0.4
    rng = np.random.default_rng(0)
    resp = np.where(p.t_s >= tap, np.exp(-(p.t_s - tap)) * np.cos(2 * np.pi * 2 * (p.t_s - tap)), 0.0)
    p.y = np.vstack([resp, 0.5 * resp]) + 0.01 * rng.standard_normal((2, p.t_s.size))
    assert tap < _after_tap(p, (0.0, 10.0)) < tap + 0.2
    # a window that starts on the response already stays where it is
    assert _after_tap(p, (0.5, 10.0)) == 0.5
