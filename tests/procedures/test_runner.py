"""The runner on the fake rig, in simulated time: trips with their motor-command bounds, operator, Ctrl-C."""

from __future__ import annotations

import numpy as np
import pytest
from fakerig import FakeSpeedLoop, TruthAssessor, fake_prediction, make_rig
from world import small_plan

from whirlrig.procedures.events import EventKind
from whirlrig.procedures.machine import ProcedureMachine
from whirlrig.procedures.operator import ScriptedOperator
from whirlrig.procedures.runner import Runner
from whirlrig.base.clock import NS_PER_S
from whirlrig.rig.recording import Recorder, RecordingReader, read_channels

MEASURED: dict = {}       # fault -> motor-command delays [s], for the report (printed by the last test)


def make_runner(plan=None, *, rig=None, record=None, operator=None, prediction=None, decide=None,
                loop_gains=(0.01, 0.02), assessor=None, max_duration_s=900.0):
    # STOP at once (the plans' default since issue 9); the ramp has its own test
    plan = plan or small_plan("safety.motor_ramp_down_s=0")
    rig = rig or make_rig()
    m = ProcedureMachine(plan, decide=decide)
    rec = Recorder(record) if record else None
    r = Runner(m, rig, clock=rig.clock, speed_loop=FakeSpeedLoop(rig.pwm, rig.tach, rig.clock, *loop_gains),
               recorder=rec, assessor=assessor or TruthAssessor(rig.twin),
               predictor=lambda c: prediction or fake_prediction(),
               operator=operator or ScriptedOperator(rig.clock), max_duration_s=max_duration_s)
    return r, m, rig


def at_state(runner, state, step=None, fn=None):
    """Call ``fn(now_ns)`` the first time the machine enters ``state`` (of step ``step``)."""
    fired = []

    def sink(e):
        if (not fired and e.kind is EventKind.TRANSITION and e.data["to"] == state
                and (step is None or e.step == step)):
            fired.append(e.t_ns)
            fn(e.t_ns)

    runner.machine.events.subscribe(sink)
    return fired


def test_small_campaign_on_the_fake_rig_completes(tmp_path):
    r, m, rig = make_runner(record=tmp_path / "run.mcap")
    res = r.run()
    assert res.outcome == "done" and res.exit_code == 0 and res.final_state == "DONE"
    # issue 10: at 10 m/s the toy twin's damping, 0.34 +- 0.10 %, stands only 1.4 std above the 0.2 % limit:
    # too uncertain to decide, so the dwell is extended once (max_holds 1) with one more tap - four
    # assessments and four taps (three before the go/no-go under uncertainty), the extension's window
    # starting where the step's first one did
    assert len(res.assessments) == 4 and res.bus.total_lost == 0
    a3, a4 = res.assessments[2:]
    assert a3.step_index == a4.step_index == 2 and a4.t0_ns == a3.t0_ns and a4.t1_ns > a3.t1_ns
    assert rig.twin.duty == 0.0 and rig.twin.rpm < 300
    assert len(rig.twin.taps) == 4
    # the rotor was held within +-10 rpm while acquiring
    rd = RecordingReader(tmp_path / "run.mcap")
    assert rd.complete
    t, c = rd.batch("/tach/rpm")
    for w in rd.steps():
        sel = (t / NS_PER_S >= w.t0_s) & (t / NS_PER_S < w.t1_s)
        assert np.all(np.abs(c["rotor_speed_rpm"][sel] - 2000.0) < 10.0)
    ts, ch = read_channels(rd, ["pitch", "yaw"], step=1)
    assert ts.size == pytest.approx(4.0 * 200, abs=2) and set(ch) == {"pitch", "yaw"}
    assert {"/accel", "/tach/rpm", "/tunnel", "/pwm/status", "/pwm/command", "/procedure/events",
            "/procedure/state", "/procedure/windows", "/procedure/assessment"} <= set(rd.topics())
    assert rd.metadata["outcome"]["outcome"] == "done" and "prediction.json" in rd.attachments
    states = [m_["state"] for m_ in rd.messages("/procedure/state")]
    assert states[0] == "PREFLIGHT" and states[-1] == "DONE"


def test_campaign_through_the_onset_stops_on_the_damping_limit():
    plan = small_plan("tunnel.steps.range.start_m_s=10.0", "tunnel.steps.range.stop_m_s=12.0")
    r, m, rig = make_runner(plan, prediction=fake_prediction(11.2))
    res = r.run()
    assert res.outcome == "safe" and res.exit_code == 3 and res.trip.interlock == "damping"
    v_last = res.assessments[-1].v_m_s
    # true V_crit 11.2 m/s; 0.2 % is reached at 10.9 m/s on the toy twin: the 11.0 step trips
    assert 10.9 <= v_last <= 11.6
    assert res.trip_to_motor_s == 0.0
    assert res.max_abs_accel < 20.0 and rig.twin.duty == 0.0


def _delay(rig, t_fault_ns):
    t_cmd = rig.pwm.duty_zero_commanded_at()
    assert t_cmd is not None, "the motor was never commanded to 0"
    return (t_cmd - t_fault_ns) / NS_PER_S


FAULTS = {
    # name: (apply(rig), extra make_runner kwargs, bound beyond one tick [s])
    "acceleration": (lambda rig: setattr(rig.twin, "qb", 0.1 + 0j), {}, 0.05),
    "overspeed": (lambda rig: setattr(rig.faults, "tach_rpm_offset", 400.0), {}, 0.0),
    "rpm_band": (lambda rig: setattr(rig.faults, "tach_rpm_offset", 100.0), {"loop_gains": (0.0, 0.0)}, 0.5),
    "tach_lost": (lambda rig: setattr(rig.faults, "tach_lost", True), {}, 0.5),
    "accel_stale": (lambda rig: setattr(rig.faults, "accel_stall", True), {}, 0.25),
    "accel_lost": (lambda rig: setattr(rig.faults, "accel_drop_next", 2), {}, 0.0),
    "device_fault": (lambda rig: setattr(rig.faults, "accel_timeout", True), {}, 0.0),
}


@pytest.mark.parametrize("name", list(FAULTS))
def test_each_interlock_on_the_rig_commands_the_motor_to_zero_within_the_bound(name):
    apply, kw, extra = FAULTS[name]
    r, m, rig = make_runner(**kw)
    fired = at_state(r, "ACQUIRE", step=1, fn=lambda t: apply(rig))
    # issue 9: SAFE needs the rotor proven at rest; a tachometer still off by 400 rpm or lost would rightly
    # end UNSAFE_UNCONFIRMED (tests/rig/test_fault_matrix.py), so here the sensor is repaired once the rig stops
    at_state(r, "STOPPING", fn=lambda t: (setattr(rig.faults, "tach_rpm_offset", 0.0),
                                          setattr(rig.faults, "tach_lost", False)))
    res = r.run()
    expect = "accel_stale" if name == "accel_lost" else name
    assert res.trip is not None and res.trip.interlock == expect, res.reason
    assert res.exit_code == 3 and res.final_state == "SAFE"
    delay = _delay(rig, fired[0])
    MEASURED[name] = delay
    bound = extra + r.plan.tick_s + 1e-9
    assert delay <= bound, f"{name}: {delay:.3f} s > {bound:.3f} s"
    assert rig.twin.duty == 0.0 and rig.tunnel.calls[-1][2] == (0.0,)       # motor off, tunnel to its minimum
    assert res.trip_to_motor_s == 0.0                                       # same tick as the trip


def test_tunnel_overspeed_trips_one_persistence_after_the_limit_is_crossed():
    r, m, rig = make_runner()
    crossed = []
    limit = r.plan.max_speed_m_s + r.plan.limits.tunnel_over_plan_m_s

    def probe(item):
        if not crossed and item.channel == "tunnel" and item.values[0] > limit:
            crossed.append(item.t_ns)

    r.bus.subscribe(probe, name="probe")
    at_state(r, "ACQUIRE", step=1, fn=lambda t: setattr(rig.twin, "tunnel_runaway_m_s", 14.0))
    res = r.run()
    assert res.trip.interlock == "tunnel_overspeed"
    delay = _delay(rig, crossed[0])
    MEASURED["tunnel_overspeed"] = delay
    assert delay <= r.plan.limits.tunnel_persistence_s + r.plan.tick_s + 1e-9


def test_margin_to_the_predicted_v_crit_trips_when_the_tunnel_passes_it():
    # predicted V_crit 9.3 m/s, margin -0.5 (the plan's default before the ground test, -0.3 since): the tunnel
    # may not exceed 9.8 m/s for 1 s
    r, m, rig = make_runner(small_plan("safety.motor_ramp_down_s=0", "limits.margin_predicted_v_crit_m_s=-0.5"),
                            prediction=fake_prediction(9.3), decide=lambda mm, a: ("go", "always go (test)"))
    crossed = []
    r.bus.subscribe(lambda it: crossed.append(it.t_ns) if (not crossed and it.channel == "tunnel"
                                                             and it.values[0] > 9.8) else None, name="probe")
    res = r.run()
    assert res.trip.interlock == "margin_predicted_v_crit"
    delay = _delay(rig, crossed[0])
    MEASURED["margin_predicted_v_crit"] = delay
    assert delay <= r.plan.limits.tunnel_persistence_s + r.plan.tick_s + 1e-9


def test_damping_and_extrapolated_margin_trip_at_assess():
    rig = make_rig(v_crit=9.9)
    # issue 10: the damping interlock trips on a significant violation only; with the toy identification's
    # 0.1 % std the 0.17 % below would not be one (0.3 std), so this test's identification is given 0.01 %
    r, m, rig = make_runner(small_plan("limits.margin_extrapolated_v_crit_m_s=0.0"),
                            decide=lambda mm, a: ("go", "always go (test)"), rig=rig,
                            assessor=TruthAssessor(rig.twin, damping_std=0.0001))
    res = r.run()
    # toy V_crit 9.9: at 9.5 m/s zeta = 0.012 x 0.4 / 2.9 = 0.17 +- 0.01 %, significantly below 0.2 %; the
    # extrapolation (9.9) is 0.4 m/s ahead: OK
    assert res.trip.interlock == "damping" and res.assessments[-1].step_index == 1
    assert res.trip_to_motor_s == 0.0


def test_ctrl_c_commands_the_motor_at_once_and_goes_safe(tmp_path):
    r, m, rig = make_runner(record=tmp_path / "int.mcap")
    fired_at = at_state(r, "SETTLE", step=1, fn=lambda t: setattr(rig.faults, "interrupt_at_ns", t + 300_000_000))
    res = r.run()
    assert res.outcome == "interrupted" and res.exit_code == 130 and res.trip.interlock == "interrupt"
    t_cmd = rig.pwm.duty_zero_commanded_at()
    assert t_cmd is not None
    t_int = fired_at[0] + 300_000_000
    MEASURED["interrupt"] = (t_cmd - t_int) / NS_PER_S
    assert 0 <= t_cmd - t_int <= r.plan.tick_s * NS_PER_S     # the first poll after the interrupt time
    ops = [e for e in res.events if e.kind is EventKind.OPERATOR and "Ctrl-C" in e.message]
    assert ops and ops[0].t_ns == t_cmd, "the motor command is issued in the Ctrl-C handler itself"
    rd = RecordingReader(tmp_path / "int.mcap")
    assert rd.complete and rd.metadata["outcome"]["outcome"] == "interrupted"


def test_second_ctrl_c_stops_waiting_for_rest():
    r, m, rig = make_runner(small_plan("safety.rest_timeout_s=120"))
    rig.twin.v_crit = 50.0

    class TwiceOperator(ScriptedOperator):
        n = 0

        def poll(self):
            # issue 9: the rig waits for rest in STOPPING (SAFE is only the confirmed end)
            if self.clock.now_ns() > 20 * NS_PER_S and self.n < 2 and m.state.value in ("ACQUIRE", "STOPPING"):
                if self.n == 0 or m.state.value == "STOPPING":
                    self.n += 1
                    raise KeyboardInterrupt
            return super().poll()

    r.operator = TwiceOperator(rig.clock)
    res = r.run()
    assert res.exit_code == 130 and res.final_state == "SAFE"
    assert any("second Ctrl-C" in e.message for e in res.events)
    assert rig.twin.duty == 0.0


def test_pause_resume_skip_and_abort_from_the_operator():
    plan = small_plan("tunnel.steps.range.stop_m_s=11.0")          # 9 ... 11 m/s, 5 steps
    rig = make_rig()
    op = ScriptedOperator(rig.clock, [(16.0, "pause"), (26.0, "resume"), (40.0, "skip"), (47.0, "abort")])
    r, m, _ = make_runner(plan, rig=rig, operator=op)
    held = []
    r.bus.subscribe(lambda it: held.append((it.t_ns, it.values[0], it.values[1]))
                    if it.channel == "tunnel" and m.state.value == "PAUSED" else None, name="probe")
    res = r.run()
    words = [(e.data["word"], e.data["accepted"]) for e in res.events if e.kind is EventKind.OPERATOR]
    assert words == [("pause", True), ("resume", True), ("skip", True), ("abort", True)]
    assert res.outcome == "aborted" and res.exit_code == 4 and res.reason == "operator abort"
    # while paused the rig held its condition: the tunnel setpoint did not move and the speed stayed in band
    assert held and len({round(h[2], 6) for h in held}) == 1
    assert max(abs(h[1] - h[2]) for h in held) < 0.3
    skipped = [e for e in res.events if e.kind is EventKind.TRANSITION and "skipped" in e.message]
    assert len(skipped) == 1


def test_prompts_are_answered_by_the_scripted_operator():
    plan = small_plan("acquisition.excitation.kind=operator_tap")
    rig = make_rig()
    op = ScriptedOperator(rig.clock, auto_ack_s=2.0)
    r, m, _ = make_runner(plan, rig=rig, operator=op)
    res = r.run()
    # three steps and the extension of the third (issue 10: its damping is too close to the limit to decide)
    assert res.outcome == "done" and len(op.prompts) == 4
    assert all("Tap the pylon tip" in p for _, p in op.prompts)
    assert any(e.kind is EventKind.PROMPT for e in res.events)


def test_pwm_duty_failure_falls_back_to_stop():
    r, m, rig = make_runner()
    at_state(r, "ACQUIRE", step=0, fn=lambda t: setattr(rig.faults, "pwm_set_duty_fail", True))
    res = r.run()
    assert res.trip.interlock == "device_fault" and "set_duty" in res.reason
    t_trip = res.trip.t_ns
    assert any(what == "stop" and t == t_trip for t, what, _ in rig.pwm.calls)
    assert rig.twin.duty == 0.0


def test_unreachable_pwm_leaves_it_to_the_controllers_watchdog():
    r, m, rig = make_runner()
    at_state(r, "ACQUIRE", step=0, fn=lambda t: setattr(rig.faults, "pwm_fail", True))
    res = r.run()
    assert res.trip.interlock == "device_fault"
    assert any("PWM unreachable" in e.message for e in res.events)
    assert rig.pwm.watchdog_tripped and rig.twin.duty == 0.0


def test_runs_on_the_same_seed_are_identical():
    def once():
        r, m, rig = make_runner(rig=make_rig(seed=7))
        res = r.run()
        return [(e.t_ns, e.message) for e in res.events], res.bus.total_published

    assert once() == once()


def test_background_assessment_keeps_the_loop_ticking():
    """In real time the identification runs in a worker thread; the machine waits in ASSESS meanwhile."""
    import threading

    plan = small_plan()
    rig = make_rig()
    gate = threading.Event()
    truth = TruthAssessor(rig.twin)
    ticks_while_waiting = []

    released = set()

    def slow_assessor(req, window, prediction):
        assert window is not r.windows                       # the worker reads its own copy
        gate.wait(timeout=10)
        gate.clear()
        return truth(req, window, prediction)

    r, m, _ = make_runner(plan, rig=rig, assessor=slow_assessor)
    r._executor = __import__("concurrent.futures").futures.ThreadPoolExecutor(max_workers=1)

    def on_event(e):
        if e.kind is EventKind.COMMAND and e.data.get("command") == "RequestAssessment":
            ticks_while_waiting.append(r._ticks)

    m.events.subscribe(on_event)
    orig_tick = r._tick

    def tick():
        orig_tick()
        n = len(ticks_while_waiting)
        if (m.state.value == "ASSESS" and n and n not in released
                and r._ticks - ticks_while_waiting[-1] >= 25):
            released.add(n)                                   # release each analysis once,
            gate.set()                                        # after 25 loop ticks

    r._tick = tick
    res = r.run()
    # three steps and the extended dwell of the third (issue 10: too close to the limit to decide)
    assert res.outcome == "done" and len(res.assessments) == 4, res
    steps = [e for e in res.events if e.kind is EventKind.TRANSITION and e.data["from"] == "ASSESS"]
    assess_in = [e for e in res.events if e.kind is EventKind.TRANSITION and e.data["to"] == "ASSESS"]
    # the loop kept ticking (>= 25 ticks = 0.5 s of run time) while the analysis ran
    assert all((b.t_ns - a.t_ns) / NS_PER_S >= 0.5 for a, b in zip(assess_in, steps))


def test_zz_report_measured_bounds(capsys):
    if not MEASURED:
        pytest.skip("needs the trip tests of this module to have run")
    with capsys.disabled():
        print("\ntrip-to-motor-command (simulated time, fault -> duty 0 at the driver):",
              {k: (None if v is None else round(v, 3)) for k, v in sorted(MEASURED.items())})
    assert MEASURED
