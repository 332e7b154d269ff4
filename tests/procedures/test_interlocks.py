"""Interlocks: trip condition, persistence, reset with hysteresis, reason; and each one taking the machine SAFE."""

from __future__ import annotations

from dataclasses import replace

import pytest
from fakerig import fake_prediction
from world import World, drive, small_plan, transitions

from whirlrig.procedures.commands import Assessment, ModeEstimate, MotorOff, Observations, TunnelStop
from whirlrig.procedures.interlocks import (AccelerationLimit, AccelStale, DampingLimit, DeviceFault,
                                            InterlockContext, OperatorInterrupt, Overspeed, RpmBand, TachLost,
                                            TunnelOverspeed, VcritMargin, default_interlocks)
from whirlrig.procedures.machine import ProcedureMachine, State
from whirlrig.base.clock import NS_PER_S

MS = 1_000_000
AT_SPEED = InterlockContext(state="ACQUIRE", spun_up=True, heartbeat_on=True)


def ok_obs(**kw) -> Observations:
    base = Observations(rpm=2000.0, tach_state="ok", duty_percent=40.0, tunnel_speed_m_s=9.0, accel_rms=0.3,
                        accel_peak=1.0, accel_last_ns=0, devices_alive={"pwm": True})
    return replace(base, **kw)


def test_acceleration_limit_trips_on_peak_or_rms_and_resets_with_hysteresis():
    lk = AccelerationLimit(rms_rad_s2=4.0, peak_rad_s2=10.0, reset_fraction=0.7)
    assert lk.check(0, ok_obs(), AT_SPEED) is None
    t = lk.check(1, ok_obs(accel_peak=12.5), AT_SPEED)
    assert t is not None and "peak 12.50 rad/s2 above the limit 10 rad/s2" in t.reason and "flutter onset" in t.reason
    assert lk.tripped
    assert lk.check(2, ok_obs(accel_peak=8.0), AT_SPEED) is None and lk.tripped      # 8 > 0.7 * 10: still tripped
    lk.check(3, ok_obs(accel_peak=6.0), AT_SPEED)
    assert not lk.tripped                                                              # cleared below 7
    t = lk.check(4, ok_obs(accel_rms=4.2), AT_SPEED)
    assert t is not None and "RMS 4.20" in t.reason


def test_overspeed_trips_in_every_state_at_once():
    lk = Overspeed(2300.0)
    for state in ("IDLE", "PREFLIGHT", "SPIN_UP", "PAUSED", "SPIN_DOWN"):
        lk = Overspeed(2300.0)
        t = lk.check(5, ok_obs(rpm=2400.0), InterlockContext(state=state))
        assert t is not None and t.t_ns == t.since_ns == 5 and "2400 rpm above 2300" in t.reason
    assert not lk.is_clear(6, ok_obs(rpm=2250.0), AT_SPEED)     # reset below 0.95 x 2300 = 2185
    assert lk.is_clear(7, ok_obs(rpm=2100.0), AT_SPEED)
    assert Overspeed(2300.0).check(0, ok_obs(rpm=2400.0), InterlockContext(state="SAFE")) is None


def test_rpm_band_needs_persistence_and_is_armed_only_at_speed():
    lk = RpmBand(1950.0, 2050.0, persistence_s=0.5)
    assert lk.check(0, ok_obs(rpm=2100.0), InterlockContext(state="SPIN_UP", spun_up=False)) is None
    assert lk.check(0, ok_obs(rpm=2100.0), AT_SPEED) is None
    assert lk.check(400 * MS, ok_obs(rpm=2100.0), AT_SPEED) is None
    t = lk.check(500 * MS, ok_obs(rpm=2100.0), AT_SPEED)
    assert t is not None and t.since_ns == 0 and "out of the band [1950, 2050]" in t.reason and "0.50 s" in t.reason
    # a blip shorter than the persistence does not trip
    lk2 = RpmBand(1950.0, 2050.0, persistence_s=0.5)
    lk2.check(0, ok_obs(rpm=2100.0), AT_SPEED)
    lk2.check(300 * MS, ok_obs(rpm=2000.0), AT_SPEED)
    assert lk2.check(600 * MS, ok_obs(rpm=2100.0), AT_SPEED) is None


def test_tach_lost_while_spinning():
    lk = TachLost(0.5)
    assert lk.check(0, ok_obs(rpm=None, tach_state="lost"), InterlockContext(state="SPIN_UP")) is None
    assert lk.check(0, ok_obs(rpm=None, tach_state="lost"), AT_SPEED) is None
    t = lk.check(500 * MS, ok_obs(rpm=None, tach_state="lost"), AT_SPEED)
    assert t is not None and "tachometer signal lost" in t.reason


def test_accel_stale_and_lost_samples():
    lk = AccelStale(max_age_s=0.25, max_lost_samples=0)
    assert lk.check(10 ** 9, ok_obs(accel_last_ns=0), InterlockContext(state="PREFLIGHT")) is None
    assert lk.check(200 * MS, ok_obs(accel_last_ns=0), AT_SPEED) is None
    t = lk.check(300 * MS, ok_obs(accel_last_ns=0), AT_SPEED)
    assert t is not None and "0.300 s old" in t.reason
    t = AccelStale(0.25, 0).check(0, ok_obs(accel_lost_samples=3), AT_SPEED)
    assert t is not None and "3 accelerometer samples lost" in t.reason
    lk = AccelStale(0.25, 5)
    assert lk.check(0, ok_obs(accel_lost_samples=5), AT_SPEED) is None
    assert AccelStale().check(0, ok_obs(accel_last_ns=-1), AT_SPEED).reason == "no accelerometer frame received"


def test_device_fault_errors_dead_devices_and_watchdog():
    t = DeviceFault().check(0, ok_obs(device_errors=("pwm.set_duty: device 'pwm': timeout",)), AT_SPEED)
    assert t is not None and "device 'pwm': timeout" in t.reason
    t = DeviceFault().check(0, ok_obs(devices_alive={"accel": False, "pwm": True}), AT_SPEED)
    assert t is not None and "device not alive: accel" in t.reason
    t = DeviceFault().check(0, ok_obs(heartbeat_ok=False), AT_SPEED)
    assert t is not None and "watchdog" in t.reason
    assert DeviceFault().check(0, ok_obs(heartbeat_ok=False), replace(AT_SPEED, heartbeat_on=False)) is None


def test_tunnel_overspeed_with_persistence():
    lk = TunnelOverspeed(13.5, persistence_s=1.0)
    assert lk.check(0, ok_obs(tunnel_speed_m_s=14.0), AT_SPEED) is None
    t = lk.check(10 ** 9, ok_obs(tunnel_speed_m_s=14.0), AT_SPEED)
    assert t is not None and "14.00 m/s above the plan's limit 13.50" in t.reason
    assert not lk.is_clear(0, ok_obs(tunnel_speed_m_s=13.4), AT_SPEED) and lk.is_clear(0, ok_obs(tunnel_speed_m_s=13.2), AT_SPEED)


def _assessment(zb, zf=0.02, std=0.0005, vc=None, v=11.0):
    return Assessment(1, 8, v, 2000.0, 0, 1, (ModeEstimate("backward", 2.0, zb, 0.01, std),
                                              ModeEstimate("forward", 3.6, zf, 0.01, std)), vc)


def test_damping_limit_on_the_least_damped_credible_whirl_mode():
    lk = DampingLimit(0.002, max_std=0.01)
    assert lk.check(0, ok_obs(), AT_SPEED) is None                                      # no assessment yet
    assert lk.check(0, ok_obs(), replace(AT_SPEED, assessment=_assessment(0.008))) is None
    t = lk.check(0, ok_obs(), replace(AT_SPEED, assessment=_assessment(0.008, zf=0.001)))
    assert t is not None and t.reason.startswith("forward whirl mode damping ratio 0.10 % below the limit 0.20 %")
    # an estimate with a large std is not credible (ASSESS holds the step instead)
    assert DampingLimit(0.002, max_std=0.01).check(0, ok_obs(), replace(AT_SPEED, assessment=_assessment(0.001, std=0.02))) is None
    # reset: above min + 0.2 %
    assert not lk.is_clear(0, ok_obs(), replace(AT_SPEED, assessment=_assessment(0.003)))
    assert lk.is_clear(0, ok_obs(), replace(AT_SPEED, assessment=_assessment(0.005)))


def test_v_crit_margins_predicted_and_extrapolated():
    pred = fake_prediction(11.4)
    lk = VcritMargin("predicted", -0.5, persistence_s=1.0)
    ctx = replace(AT_SPEED, prediction=pred)
    assert lk.check(0, ok_obs(tunnel_speed_m_s=11.8), ctx) is None                    # margin -0.4 >= -0.5
    assert lk.check(0, ok_obs(tunnel_speed_m_s=12.0), ctx) is None                    # -0.6: persistence
    t = lk.check(10 ** 9, ok_obs(tunnel_speed_m_s=12.0), ctx)
    assert t is not None and lk.name == "margin_predicted_v_crit" and "-0.60 m/s" in t.reason
    ex = VcritMargin("extrapolated", 0.5, persistence_s=0.0)
    assert ex.check(0, ok_obs(tunnel_speed_m_s=11.0), AT_SPEED) is None               # nothing extrapolated yet
    t = ex.check(0, ok_obs(tunnel_speed_m_s=11.0), replace(AT_SPEED, assessment=_assessment(0.01, vc=11.3)))
    assert t is not None and "extrapolated V_crit 11.30" in t.reason
    with pytest.raises(ValueError):
        VcritMargin("guessed", 0.0)


def test_operator_interrupt():
    t = OperatorInterrupt().check(0, ok_obs(interrupted=True), InterlockContext(state="IDLE"))
    assert t is not None and "Ctrl-C" in t.reason


def test_default_interlocks_follow_the_plan():
    plan = small_plan()
    names = [lk.name for lk in default_interlocks(plan)]
    assert names == ["interrupt", "acceleration", "overspeed", "rpm_band", "tach_lost", "accel_stale", "device_fault",
                     "tunnel_overspeed", "damping", "margin_predicted_v_crit", "margin_extrapolated_v_crit",
                     # issue 9: sensor health, recording and software faults
                     "accel_status", "frozen_sensor", "recording", "internal_fault"]
    plan2 = small_plan("limits.margin_predicted_v_crit_m_s=null")
    assert "margin_predicted_v_crit" not in [lk.name for lk in default_interlocks(plan2)]


# ------------------------------------------------------------------- each interlock takes the machine SAFE

# name, the observation field forced, its value, extra world setup, persistence [s]
CASES = [
    ("acceleration", {"accel_peak": 25.0}, 0.0),
    ("acceleration", {"accel_rms": 5.0}, 0.0),
    ("overspeed", {"rpm": 2500.0}, 0.0),
    ("rpm_band", {"rpm": 2080.0}, 0.5),
    ("tach_lost", {"rpm": None, "tach_state": "lost"}, 0.5),
    ("accel_stale", {"accel_last_ns": 1}, 0.25),
    ("accel_stale", {"accel_lost_samples": 2}, 0.0),
    ("device_fault", {"device_errors": ("accel.poll: device 'accel': no CAN frame for 0.2 s",)}, 0.0),
    ("device_fault", {"heartbeat_ok": False}, 0.0),
    ("tunnel_overspeed", {"tunnel_speed_m_s": 11.0}, 1.0),
    ("margin_predicted_v_crit", {"tunnel_speed_m_s": 9.9}, 1.0),
    ("interrupt", {"interrupted": True}, 0.0),
]


@pytest.mark.parametrize("name,forced,persistence", CASES, ids=[f"{c[0]}-{next(iter(c[1]))}" for c in CASES])
@pytest.mark.parametrize("state", [State.SETTLE, State.ACQUIRE, State.PAUSED])
def test_each_interlock_trips_the_machine_to_safe_motor_first_within_the_bound(name, forced, persistence, state):
    plan = small_plan()          # tick 20 ms; tunnel limit 10 + 0.5 m/s; predicted V_crit 9.3 with margin -0.5
    w = World(plan, prediction=fake_prediction(9.3) if name == "margin_predicted_v_crit" else None)
    m = ProcedureMachine(plan)
    if state is State.PAUSED:
        drive(m, w, 600, stop=lambda mm: mm.state is State.SETTLE)
        w.operator.append((m._now / NS_PER_S, "pause"))
        drive(m, w, 600, stop=lambda mm: mm.state is State.PAUSED)
    else:
        drive(m, w, 600, stop=lambda mm: mm.state is state)
    t_fault = (m._now + 20 * MS) / NS_PER_S
    for k, v in forced.items():
        w.overrides[k] = (t_fault, (t_fault * NS_PER_S - 10 ** 9) if k == "accel_last_ns" else v)
    cmds = drive(m, w, 600, stop=lambda mm: mm.state in (State.STOPPING, State.SAFE))
    # issue 9: SAFE needs the rig confirmed at rest; a reading forced for ever (2500 rpm, 11 m/s) would
    # rightly end UNSAFE_UNCONFIRMED, so the faulty reading goes once the machine stops the rig
    w.overrides.clear()
    cmds += drive(m, w, 600)
    assert m.state is State.SAFE, f"{name} did not trip"
    assert m.trip.interlock == name
    first = next((t, cs) for t, cs in cmds if any(isinstance(c, MotorOff) for c in cs))
    assert isinstance(first[1][0], MotorOff), "the motor command comes first in the trip tick"
    assert any(isinstance(c, TunnelStop) for c in first[1])
    delay = first[0] / NS_PER_S - t_fault
    bound = (0.0 if name == "accel_stale" and "accel_last_ns" in forced else persistence) + plan.tick_s + 1e-9
    if "accel_last_ns" in forced:
        bound = plan.tick_s + 1e-9        # the forced sample is already 1 s old: stale at once
    assert delay <= bound, f"{name}: trip to motor command {delay:.3f} s > bound {bound:.3f} s"
    assert delay >= persistence - plan.tick_s - 1e-9 or "accel_last_ns" in forced
    assert m.exit_code == (130 if name == "interrupt" else 3)
    assert (state.value, "STOPPING") in transitions(m) and ("STOPPING", "SAFE") in transitions(m)


def test_damping_interlock_trips_at_assess():
    plan = small_plan()
    w = World(plan, zeta=lambda v: 0.01 if v < 9.7 else 0.001)
    m = ProcedureMachine(plan)
    drive(m, w, 600)
    assert m.state is State.SAFE and m.trip.interlock == "damping"
    assert m.assessments[-1].step_index == 2 and ("ASSESS", "STOPPING") in transitions(m)


def test_extrapolated_margin_interlock_trips():
    plan = small_plan("limits.margin_extrapolated_v_crit_m_s=0.0")
    w = World(plan, v_crit_extrapolated=lambda v: 9.4)        # extrapolated V_crit 9.4, at 9.5 m/s the margin is < 0
    # the default decision would stop before 9.5 m/s; an always-go rule shows the interlock on its own
    m = ProcedureMachine(plan, decide=lambda mm, a: ("go", "test: always go"))
    drive(m, w, 600)
    assert m.state is State.SAFE
    assert m.trip.interlock in ("margin_extrapolated_v_crit",)
    assert "extrapolated V_crit 9.40" in m.reason


def test_a_tripped_interlock_keeps_the_next_run_from_starting_until_it_resets():
    plan = small_plan()
    locks = default_interlocks(plan)
    acc = next(lk for lk in locks if lk.name == "acceleration")
    acc.check(0, ok_obs(accel_peak=20.0), AT_SPEED)
    assert acc.tripped
    w = World(plan)
    w.overrides["accel_peak"] = (0.0, 8.0)       # below the trip, above the reset level (7)
    m = ProcedureMachine(plan, interlocks=locks)
    drive(m, w, 600)
    assert m.trip.interlock == "preflight" and "interlock 'acceleration' not clear" in m.reason


# ------------------------------------------------------------------ issue 9: sensors believed only when healthy

def test_accelerometer_status_bits_trip_after_their_persistence():
    from whirlrig.procedures.interlocks import AccelStatus

    lk = AccelStatus(persistence_s=0.1)
    assert lk.check(0, ok_obs(accel_flagged=3, accel_flags="fifo_overflow"), AT_SPEED) is None
    assert lk.check(20 * MS, ok_obs(), AT_SPEED) is None                    # a lone FIFO hiccup: no trip
    trips = [lk.check((100 + 20 * k) * MS, ok_obs(accel_flagged=10, accel_flags="sensor_fault"), AT_SPEED)
             for k in range(6)]
    assert trips[:5] == [None] * 5                                          # flagged in every tick for 0.1 s
    t = trips[5]
    assert t is not None and "sensor_fault" in t.reason and t.t_ns - t.since_ns == 100 * MS


def _act(ns, **chan):
    base = {"pitch_acc_rad_s2": 0.5, "yaw_acc_rad_s2": 0.5, "node1_z_m_s2": 0.02, "node2_z_m_s2": 0.03}
    return {"accel_activity": base | chan, "accel_activity_ns": ns}


def test_a_frozen_channel_trips_when_constant_or_collapsed():
    from whirlrig.procedures.interlocks import FrozenSensor

    lk = FrozenSensor(ratio=0.1)
    t = lk.check(0, ok_obs(**_act(1), accel_constant=("node1_z_m_s2",)), AT_SPEED)
    assert t is not None and "node1_z_m_s2 constant" in t.reason and "2000 rpm" in t.reason
    # the other node's same axis cross-checks: node 1 moves 100 x less
    t = FrozenSensor().check(0, ok_obs(**_act(1, node1_z_m_s2=0.0003)), AT_SPEED)
    assert t is not None and "node1_z_m_s2" in t.reason and "node2_z_m_s2" in t.reason
    # every channel collapses together at the same rpm: the rotor lines say the sensors died
    lk = FrozenSensor(ratio=0.1)
    for k in range(4):
        assert lk.check(k, ok_obs(**_act(k + 1)), AT_SPEED) is None
    t = lk.check(10, ok_obs(**_act(10, pitch_acc_rad_s2=0.01, yaw_acc_rad_s2=0.01, node1_z_m_s2=0.0004,
                                   node2_z_m_s2=0.0006)), AT_SPEED)
    assert t is not None and "collapsed" in t.reason and "every channel collapsed together" in t.reason
    # not while the rotor is not at speed (nothing moves a sensor on a rig at rest)
    idle = InterlockContext(state="PREFLIGHT")
    assert FrozenSensor().check(0, ok_obs(**_act(1), accel_constant=("node1_z_m_s2",)), idle) is None


def test_a_lower_rpm_restarts_the_reference_instead_of_tripping():
    from whirlrig.procedures.interlocks import FrozenSensor

    lk = FrozenSensor(ratio=0.1)
    for k in range(4):
        lk.check(k, ok_obs(**_act(k + 1)), AT_SPEED)
    quiet = _act(10, pitch_acc_rad_s2=0.01, yaw_acc_rad_s2=0.01, node1_z_m_s2=0.0004, node2_z_m_s2=0.0006)
    assert lk.check(10, ok_obs(rpm=1000.0, **quiet), AT_SPEED) is None


def test_recording_and_software_faults_trip_and_a_signal_is_named():
    from whirlrig.procedures.interlocks import InternalFault, RecordingFailure

    t = RecordingFailure().check(0, ok_obs(recording_error="OSError: [Errno 28] No space left on device"), AT_SPEED)
    assert t is not None and "No space left" in t.reason
    t = InternalFault().check(0, ok_obs(internal_errors=("thread whirl-x: RuntimeError: boom",)), AT_SPEED)
    assert t is not None and "boom" in t.reason
    t = OperatorInterrupt().check(0, ok_obs(signals=1, signal_number=15), AT_SPEED)
    assert t is not None and "SIGTERM" in t.reason
