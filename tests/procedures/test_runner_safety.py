"""The runner's safety path (issue 9): nothing comes before the motor, every way out goes through it."""

from __future__ import annotations

import threading

import pytest
from fakerig import FakeSpeedLoop, TruthAssessor, fake_prediction, make_rig
from world import small_plan

from whirlrig.base.clock import NS_PER_S
from whirlrig.base.errors import RigError
from whirlrig.procedures.commands import Command
from whirlrig.procedures.events import EventKind
from whirlrig.procedures.machine import ProcedureMachine
from whirlrig.procedures.operator import ScriptedOperator
from whirlrig.procedures.runner import Runner

PLAN0 = ("safety.motor_ramp_down_s=0",)


def runner(*extra, rig=None, **kw):
    plan = small_plan(*PLAN0, *extra)
    rig = rig or make_rig()
    r = Runner(ProcedureMachine(plan), rig, clock=rig.clock,
               speed_loop=FakeSpeedLoop(rig.pwm, rig.tach, rig.clock, 0.01, 0.02),
               assessor=TruthAssessor(rig.twin), predictor=lambda c: fake_prediction(),
               operator=ScriptedOperator(rig.clock), max_duration_s=900.0, **kw)
    return r, rig


def when(r, state, fn):
    done = []

    def sink(e):
        if not done and e.kind is EventKind.TRANSITION and e.data["to"] == state:
            done.append(e.t_ns)
            fn(e.t_ns)

    r.machine.events.subscribe(sink)
    return done


def stop_times(rig):
    return [t for t, what, _ in rig.pwm.calls if what == "stop"]


def test_a_sink_failing_on_the_trip_cannot_keep_the_motor_on():
    """The recorder used to be written before STOP: a full disk ended the run with the motor driven."""
    r, rig = runner()
    when(r, "ACQUIRE", lambda t: setattr(rig.twin, "qb", 0.1 + 0j))          # flutter: the acceleration trips

    def full_disk(e):
        if e.kind is EventKind.INTERLOCK:
            raise OSError(28, "No space left on device")

    r.machine.events.subscribe(full_disk)
    res = r.run()
    assert res.trip.interlock == "acceleration" and stop_times(rig)[0] == res.trip.t_ns
    assert res.final_state == "SAFE" and rig.twin.duty == 0.0
    assert any("an event sink failed" in e.message and "No space left" in e.message for e in res.events)


class FailingRecorder:
    """A recorder whose disk fills up after ``ok`` writes (the recorder's public methods)."""

    def __init__(self, ok: int):
        self.ok, self.writes, self.closed, self.is_open, self.path = ok, 0, False, True, "full.mcap"

    def _write(self, *a, **k):
        self.writes += 1
        if self.writes > self.ok:
            raise OSError(28, "No space left on device")

    write_item = write_json = add_attachment = add_metadata = _write

    def tick(self, now_ns):
        pass

    def close(self):
        self.closed, self.is_open = True, False
        raise OSError(28, "No space left on device")            # even the close fails


def test_a_recording_failure_trips_to_safe_with_the_reason():
    rec = FailingRecorder(ok=2000)
    r, rig = runner(recorder=rec)
    res = r.run()
    assert res.trip.interlock == "recording" and "No space left on device" in res.reason
    assert res.final_state == "SAFE" and res.exit_code == 3 and rig.twin.duty == 0.0
    assert rec.closed and any("recorder close" in m and "No space left" in m for m in res.messages)


def test_a_ramp_is_reported_truthfully():
    r, rig = runner("safety.motor_ramp_down_s=1.0")
    when(r, "ACQUIRE", lambda t: setattr(rig.twin, "qb", 0.1 + 0j))
    res = r.run()
    st = res.stop
    assert st["first_reduced_s"] == 0.0 and st["zero_s"] == pytest.approx(1.0, abs=0.021)
    assert st["zero_acked"] and 1.0 < st["rest_s"] and res.final_state == "SAFE"
    duties = [(t, a[0]) for t, what, a in rig.pwm.calls if what == "set_duty" and t >= res.trip.t_ns]
    assert duties[0][0] == res.trip.t_ns and duties[0][1] < 45.0          # the first command is already lower
    assert all(b[1] <= a[1] for a, b in zip(duties, duties[1:]))          # and each next one lower still
    assert stop_times(rig)[0] == res.trip.t_ns + int(round(st["zero_s"] * NS_PER_S))


def test_an_exception_in_the_loop_stops_the_motor_at_once_and_ends_safe():
    r, rig = runner()
    boom = []

    def bug(item):
        if boom and getattr(item, "channel", "") == "tunnel":
            raise RuntimeError("a bug in a monitor")

    r.bus.subscribe(bug, name="buggy")                                      # a critical in-loop consumer
    when(r, "ACQUIRE", lambda t: boom.append(t))
    res = r.run()
    assert stop_times(rig)[0] == boom[0] + 20_000_000                       # the next tick's poll raised
    assert res.trip.interlock == "internal_fault" and "RuntimeError: a bug in a monitor" in res.reason
    assert res.final_state == "SAFE" and "rotor" in res.rest_reason and rig.twin.duty == 0.0


@pytest.mark.filterwarnings("ignore::pytest.PytestUnhandledThreadExceptionWarning")
def test_an_exception_in_another_thread_trips_the_rig():
    r, rig = runner()

    def die():
        raise RuntimeError("worker died")

    when(r, "ACQUIRE", lambda t: (th := threading.Thread(target=die, name="whirl-test")).start() or th.join())
    res = r.run()
    assert res.trip.interlock == "internal_fault" and "thread whirl-test: RuntimeError: worker died" in res.reason
    assert res.final_state == "SAFE" and threading.excepthook is not r._thread_hook


def test_the_interpreter_exit_hook_stops_the_motor():
    import atexit

    r, rig = runner()
    seen = []
    real = atexit.register
    atexit.register = lambda fn, *a, **k: seen.append(fn) or real(fn, *a, **k)
    try:
        r.run()
    finally:
        atexit.register = real
    assert seen == [r._atexit]
    r2, rig2 = runner()
    rig2.pwm.enable(True)
    r2._running = True
    r2._atexit()
    assert stop_times(rig2) and rig2.tunnel.calls[-1][2] == (0.0,)


class Latch:
    """The CLI's signal latch, with signals delivered at given run times."""

    def __init__(self, clock, times_s, signum):
        self.count, self.first = 0, 0
        self._due = sorted(int(t * NS_PER_S) for t in times_s)
        clock.on_advance(self._tick)
        self._signum = signum

    def _tick(self, now):
        while self._due and now >= self._due[0]:
            self._due.pop(0)
            self.count += 1
            self.first = self.first or self._signum


@pytest.mark.parametrize("signum,code", [(15, 143), (1, 129), (3, 131), (2, 130)])
def test_every_stop_signal_goes_safe_with_its_exit_code(signum, code):
    rig = make_rig()
    r, _ = runner(rig=rig, signals=Latch(rig.clock, [12.0], signum))
    res = r.run()
    assert res.exit_code == code and res.final_state == "SAFE" and res.trip.interlock == "interrupt"
    assert stop_times(rig)[0] - 12 * NS_PER_S <= 20_000_000                   # within one tick


def test_a_second_signal_skips_the_ramp():
    rig = make_rig()
    r, _ = runner("safety.motor_ramp_down_s=2.0", rig=rig, signals=Latch(rig.clock, [12.0, 12.3], 15))
    res = r.run()
    assert res.stop["zero_s"] == pytest.approx(0.3, abs=0.021)               # not the 2 s ramp
    assert any("second SIGTERM: STOP at once" in e.message for e in res.events)
    assert res.exit_code == 143 and res.final_state == "SAFE"


def test_commands_go_through_the_dispatch_table():
    r, rig = runner()

    class Unknown(Command):
        pass

    with pytest.raises(RigError, match="no handler"):
        r._execute(Unknown(), 0)
