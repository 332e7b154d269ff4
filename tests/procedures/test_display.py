"""The operator's console: 120 columns whatever the numbers, in place on a terminal, plain lines
elsewhere, the governing margin with its name, no margin in SAFE, steps numbered from 1."""

from __future__ import annotations

import io

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from whirlrig.base.clock import NS_PER_S, SimClock
from whirlrig.procedures.commands import Assessment, ModeEstimate
from whirlrig.procedures.display import (WIDTH, RunStatus, StatusDisplay, default_every_s, format_status,
                                         governing_margin, status_lines)
from whirlrig.procedures.events import Event, EventKind, EventLevel


def assessment(v=9.0, vce=11.28, interval=(10.9, 11.7), zb=0.0095, zbs=0.0005, error="", mismatch=None):
    return Assessment(3, 4, v, 2000.0, 0, 1,
                      (ModeEstimate("backward", 1.912, zb, 0.001, zbs, 1.905, 0.0091, mismatch),
                       ModeEstimate("forward", 3.631, 0.021, 0.002, 0.0012, 3.620, 0.0205)), vce, interval, error)


def status(state="ACQUIRE", v=9.02, vcp=11.40, a=None, step=4, **kw):
    return RunStatus(int(412.3 * NS_PER_S), state, step, 13, v, 9.0, 2001.0, 41.3, 0.84,
                     assessment() if a is None else a, vcp, **kw)


def test_the_three_lines_and_the_plain_line():
    lines = status_lines(status())
    assert lines[0].startswith("ACQUIRE    step 5/13")
    assert lines[1] == ("backward 1.912 Hz  zeta 0.95±0.05 %  pred 1.905 Hz 0.91 % | "
                        "forward 3.631 Hz  zeta 2.10±0.12 %  pred 3.620 Hz 2.05 %")
    assert "extrapolated 11.28 [10.90, 11.70] m/s" in lines[2]
    assert "margin +2.26 m/s (extrapolated governs)" in lines[2]
    plain = format_status(status())
    assert plain.startswith("[ACQUIRE  ] step  5/13") and "V_crit pred 11.40 ext 11.28" in plain
    assert "bw zeta 0.95±0.05 %" in plain and plain.endswith("margin +2.26 ext")
    assert all(len(x) <= WIDTH for x in [*lines, plain])


def test_the_margin_that_governs_is_the_smaller_and_safe_shows_none():
    assert governing_margin(status(vcp=11.0)) == pytest.approx((11.0 - 9.02, "predicted"))
    assert governing_margin(status(vcp=12.0))[1] == "extrapolated"
    assert governing_margin(status(a=assessment(vce=None)))[1] == "predicted"
    for state in ("SAFE", "DONE", "UNSAFE_UNCONFIRMED"):
        s = status(state=state)
        assert governing_margin(s) is None
        assert "margin" not in format_status(s) and "margin" not in status_lines(s)[2]
    assert governing_margin(status(vcp=None, a=assessment(vce=None))) is None


_num = st.one_of(st.none(), st.floats(-1e9, 1e9, allow_nan=False))


@settings(max_examples=150, deadline=None)
@given(state=st.sampled_from(["PREFLIGHT", "UNSAFE_UNCONFIRMED", "SET_SPEED", "ACQUIRE", "SAFE"]),
       step=st.integers(-1, 999), v=_num, vset=_num, rpm=_num, acc=_num, vcp=_num, vce=_num,
       zb=st.floats(-10, 10), zbs=st.one_of(st.none(), st.floats(0, 100)), error=st.text(max_size=300))
def test_status_fits_in_120_columns_whatever_the_numbers(state, step, v, vset, rpm, acc, vcp, vce, zb, zbs, error):
    a = assessment(v=v or 0.0, vce=vce, interval=None if vce is None else (vce - 1e6, vce + 1e6), zb=zb, zbs=zbs,
                   error=error)
    s = RunStatus(10**15, state, step, 1000, v, vset, rpm, 1e4, acc, a, vcp)
    for line in [*status_lines(s), format_status(s)]:
        assert len(line) <= WIDTH and "\n" not in line


class Tty(io.StringIO):
    def isatty(self):
        return True


def test_a_terminal_is_updated_in_place_and_a_pipe_gets_fewer_plain_lines():
    wall = SimClock()
    out = Tty()
    d = StatusDisplay(out, every_s=1.0, wall=wall)
    assert d.terminal
    for k in range(50):                                  # 50 s of run time in 5 s of wall time
        wall.advance(0.1)
        d.update(status(), force=False) if k else d.update(status())
        if k == 20:
            d.on_event(Event(k, EventKind.INTERLOCK, "SAFE", 4, "interlock 'damping' tripped", {}, EventLevel.ERROR))
    d.close()
    d.close()
    text = out.getvalue()
    assert "\x1b[" in text                               # cursor movement: rewritten in place, not scrolled
    assert "interlock 'damping' tripped" in text
    assert max(len(line) for line in text.replace("\x1b[2K", "").splitlines() if "\x1b" not in line) <= WIDTH
    # on a pipe: plain lines, only when the period has passed
    pipe = io.StringIO()
    d = StatusDisplay(pipe, every_s=10.0)
    assert not d.terminal
    for k in range(100):
        d.update(RunStatus(k * NS_PER_S, "ACQUIRE", 0, 13, 9.0, 9.0, 2000.0, 41.0, 0.5))
    lines = pipe.getvalue().splitlines()
    assert len(lines) == 10 and all(x.startswith("[ACQUIRE  ] step  1/13") for x in lines)
    assert default_every_s(Tty(), True) == 1.0 and default_every_s(io.StringIO(), True) == 10.0
    assert default_every_s(io.StringIO(), False) == 100.0


class Broken(io.StringIO):
    def write(self, s):
        raise BrokenPipeError(32, "Broken pipe")


@pytest.mark.parametrize("terminal", [False, True])
def test_a_console_that_goes_away_never_stops_the_run(terminal):
    d = StatusDisplay(Broken(), every_s=1.0, terminal=terminal, wall=SimClock())
    d.message("whirl run: start")
    d.update(status(), force=True)
    d.on_event(Event(0, EventKind.DEVICE, "SAFE", 0, "x", {}, EventLevel.WARNING))
    d.close()
    assert d.broken


def test_the_campaign_lines_name_the_step_the_limit_distance_the_updated_prediction_and_a_mismatch():
    s = status(min_damping_ratio=0.002, v_crit_predicted_interval_m_s=(11.1, 11.7), prediction_updated=True,
               a=assessment(mismatch=True))
    l1, l2, l3 = status_lines(s)
    assert l1.endswith("MODEL MISMATCH")                       # the assessor's verdict is shown
    # 1.912 Hz measured +- 0.001 against 1.905 predicted: 7 std, but 0.37 % - below the material 0.5 %
    # (analysis.mismatch); the damping agrees: no mismatch
    assert not status_lines(status(min_damping_ratio=0.002))[0].endswith("MODEL MISMATCH")
    assert l2.startswith("step 5: bw 1.912 Hz 0.95±0.05 % (lim +0.75) pred 1.905/0.91 %")
    assert "V_crit pred 11.40 [11.10, 11.70] updated" in l3 and "margin +2.26 (extr)" in l3
    assert all(len(x) <= WIDTH for x in (l1, l2, l3))
    # no margin in a ground step (tunnel off), nor while the tunnel comes down
    for kw in ({"phase": "ground"}, {"state": "SPIN_DOWN"}, {"state": "STOPPING"}, {"state": "GROUND_TEST"}):
        s = status(**kw)
        assert governing_margin(s) is None and "margin" not in format_status(s)
