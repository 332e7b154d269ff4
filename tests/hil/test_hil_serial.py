"""Hardware in the loop over pseudo-terminals: the real serial drivers against the emulated
PWM controller, tachometer and tunnel controller (drivers/sim/wire.py), every error path."""

from __future__ import annotations

import numpy as np
import pytest

from whirlrig.drivers.framing import Nak
from whirlrig.base.errors import DeviceIOError, DeviceTimeout


def ticks(devs, seconds, dt=0.02):
    for _ in range(int(round(seconds / dt))):
        devs.clock.sleep(dt)
        devs.poll()


@pytest.fixture
def wire(sim_rig):
    return sim_rig(backend="wire", seed=41)


def test_pwm_round_trip_over_the_wire(wire):
    assert type(wire.pwm).__name__ == "SerialPwm" and wire.urls["pwm"].startswith("serial:///dev/")
    assert wire.pwm.identity == ("WHIRL-PWM", "1.0")
    wire.pwm.enable(True)
    wire.pwm.set_duty(30.0)
    ticks(wire, 2.0)
    st = wire.pwm.status()
    fw = wire.twin.pwm_fw
    assert st.duty_percent == pytest.approx(fw.applied_duty) == 30.0
    assert st.enabled and st.current_A == pytest.approx(fw.motor_current_A, abs=0.01)
    h = wire.pwm.health()
    assert h.frames_ok > 50 and h.frames_bad == 0 and h.retries == 0


def test_dropped_reply_is_retried_and_executed_once(wire):
    em = wire.wire.pwm
    wire.pwm.enable(True)
    n0 = em.executed
    em.faults.drop_replies = 1
    wire.pwm.stop()
    assert em.duplicates == 1                      # the retry was answered from the stored reply
    assert em.executed == n0 + 1                   # STOP executed once
    h = wire.pwm.health()
    assert h.retries == 1 and h.timeouts == 1


@pytest.mark.parametrize("fault", ["corrupt_replies", "nak_crc", "garbage_before", "split_replies"])
def test_corrupted_noisy_or_split_replies(wire, fault):
    setattr(wire.wire.pwm.faults, fault, 2)
    wire.pwm.heartbeat()
    wire.pwm.heartbeat()
    h = wire.pwm.health()
    if fault in ("corrupt_replies", "nak_crc"):
        assert h.retries == 2                      # each failed attempt retried once
    if fault in ("corrupt_replies", "garbage_before"):
        assert h.frames_bad == 2                   # counted and skipped, never raised
    assert wire.pwm.status().enabled is False


def test_nak_is_a_protocol_error_naming_the_device(wire):
    with pytest.raises(Nak, match="device 'pwm'.*CFG,HBTO,5.*NAK RANGE.*50-10000"):
        wire.pwm._request("CFG", "HBTO", "5")


def test_silent_controller_times_out(wire):
    wire.wire.pwm.faults.silent = True
    with pytest.raises(DeviceTimeout, match="device 'pwm'.*HB.*4 attempt"):
        wire.pwm.heartbeat()
    assert wire.pwm.health().timeouts == 4
    wire.wire.pwm.faults.silent = False
    wire.pwm.heartbeat()                           # and it recovers


def test_unplugged_controller_is_an_io_error(wire):
    wire.wire.pwm.port.hang_up()
    with pytest.raises(DeviceIOError, match="device 'pwm'.*(could not reconnect|failed)") as e:
        wire.pwm.heartbeat()
    assert e.value.__cause__ is not None           # the OS / pyserial error is kept as the cause


def test_watchdog_over_the_wire(wire):
    wire.pwm.enable(True)
    wire.pwm.set_duty(30.0)
    ticks(wire, 2.0)
    assert wire.twin.pwm_fw.enabled
    wire.clock.sleep(1.2)                          # host silent for longer than heartbeat_timeout_s
    st = wire.pwm.status()
    assert st.heartbeat_ok is False and st.enabled is False and st.duty_percent == 0.0


def test_tach_stream_over_the_wire(wire):
    wire.pwm.enable(True)
    wire.pwm.set_duty(40.0)
    ticks(wire, 6.0)
    rd = wire.tach.reading()
    assert rd.state == "ok" and rd.rpm == pytest.approx(wire.twin.rpm, rel=1e-3)
    em = wire.wire.tach
    em.faults.corrupt_replies = 3
    em.faults.garbage_before = 2
    ticks(wire, 1.0)
    em.faults.drop_stream = 4                      # four frames lost on the line
    ticks(wire, 1.0)
    h = wire.tach.health()
    assert h.frames_bad >= 5
    assert h.counters["lost_frames"] == 4 + 3       # dropped, and the corrupted ones (rejected)
    assert wire.tach.reading().state == "ok"
    assert wire.tach.reading().rpm == pytest.approx(wire.twin.rpm, rel=1e-3)


def test_tach_device_silent(wire):
    wire.wire.tach.faults.silent = True
    ticks(wire, 1.0)
    rd = wire.tach.reading()
    assert rd.state == "lost" and rd.rpm is None and wire.tach.health().timeouts == 1


def test_tunnel_over_the_wire(wire):
    wire.tunnel.set_speed(8.0)
    assert wire.twin.tunnel.setpoint == 8.0
    rd = wire.tunnel.wait_settled(tolerance_m_s=0.1, hold_s=2.0, timeout_s=60.0)
    assert rd.speed_m_s == pytest.approx(8.0, abs=0.1) and rd.dp_Pa > 30.0
    with pytest.raises(Nak, match="device 'tunnel'.*NAK RANGE"):
        wire.tunnel._send_setpoint(1.0)            # below the tunnel's minimum, the firmware refuses


def test_same_physics_as_in_process(sim_rig):
    """The wire level and the in-process level are the same twin: identical readings."""
    out = []
    for backend in ("sim", "wire"):
        devs = sim_rig(backend=backend, seed=43)
        devs.pwm.enable(True)
        devs.pwm.set_duty(35.0)
        devs.tunnel.set_speed(6.0)
        acc = []
        for _ in range(150):
            rpm_before = devs.twin.rpm
            devs.clock.sleep(0.02)
            acc += [s.values for s in devs.poll() if getattr(s, "channel", "") == "accel"]
        out.append((np.concatenate(acc), devs.tach.reading().rpm, devs.twin.rpm, (devs.twin.rpm - rpm_before) / 0.02))
        devs.close()
    (a0, r0, t0, _), (a1, r1, t1, rpm_dot) = out
    assert t0 == t1                                # the same rotor speed, bit for bit
    # The wire reading may lag by the one pulse in flight on the pty. Two estimates one pulse apart share
    # no endpoint, so with the twin's pulse jitter sigma (`tach_jitter_s`, 20 us) they differ by 2 sigma / (R T_rev) rms
    # (drivers/tach.py step 1; R revolutions averaged), plus the spin-up's rpm_dot x one pulse interval.
    # A fixed 1e-4 was tighter than that and failed by 0.2 rpm (1.3e-4) on a loaded machine.
    est = devs.tach.estimator
    jitter_rel = 2 * devs.twin.tach_jitter_s / (est.revs * 60.0 / t1)
    one_pulse_rpm = 4 * jitter_rel * t1 + abs(rpm_dot) * 60.0 / (est.m * t1)
    assert abs(r0 - r1) <= one_pulse_rpm, (r0, r1, one_pulse_rpm)
    n = min(len(a0), len(a1))
    assert n > 1400 and np.allclose(a0[:n], a1[:n])
