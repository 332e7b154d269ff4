"""No crossing extrapolated in range is said, with what the steps exclude: the interval's lower end.

Before, an extrapolation with no crossing in range left the Assessment empty, and the event log, the
console and the step table showed nothing at all, while ``whirl analyze`` said "no crossing predicted up
to 19.6 m/s". Seen on a twin whose truth has Theodorsen lift (measured damping above the quasi-steady
prediction at every step): steps 10-17 showed no extrapolation (README, "When the aerodynamics are wrong").
"""

from __future__ import annotations

import io
import math
from types import SimpleNamespace

from whirlrig.analysis.extrapolate import FlutterExtrapolation
from whirlrig.procedures.assess import _v_crit
from whirlrig.procedures.commands import Assessment, ModeEstimate
from whirlrig.procedures.display import format_status, status_lines
from whirlrig.rig.commands.run import _print_steps

from test_display import status


def _assessment(vce, interval):
    return Assessment(3, 9, 11.5, 2000.0, 0, 1, (ModeEstimate("backward", 2.25, 0.0148, 0.002, 0.0009, 2.246, 0.0044),),
                      vce, interval)


def test_no_crossing_keeps_the_lower_end_and_a_crossing_keeps_its_open_end():
    none = FlutterExtrapolation(None, (14.97, math.inf), "none", 0.9, message="no crossing predicted up to 19.6 m/s")
    assert _v_crit(none) == (None, (14.97, None))
    assert _v_crit(FlutterExtrapolation(None, (math.inf, math.inf), "none", 0.9)) == (None, None)
    assert _v_crit(FlutterExtrapolation(10.87, (9.58, math.inf), "model_informed", 0.9)) == (10.87, (9.58, None))
    assert _assessment(None, (14.97, None)).v_crit_above_m_s == 14.97
    assert _assessment(10.87, (9.58, None)).v_crit_above_m_s is None
    assert _assessment(None, None).v_crit_above_m_s is None


def test_the_console_and_the_step_table_say_it():
    a = _assessment(None, (14.97, None))
    lines = status_lines(status(v=11.5, vcp=12.05, a=a))
    assert "extrapolated > 14.97 m/s" in lines[2]
    assert "margin +0.55 m/s (predicted governs)" in lines[2]     # no crossing: the prediction governs
    assert "ext >14.97" in format_status(status(v=11.5, vcp=12.05, a=a))
    # an open upper end prints as such (it raised a TypeError in the console before)
    assert "extrapolated 10.87 [9.58, --] m/s" in status_lines(status(a=_assessment(10.87, (9.58, None))))[2]
    out = io.StringIO()
    _print_steps(SimpleNamespace(assessments=[a, _assessment(12.27, (10.39, None))]), out)
    rows = out.getvalue().splitlines()
    assert rows[-2].endswith("> 14.97") and rows[-1].endswith("12.27")
