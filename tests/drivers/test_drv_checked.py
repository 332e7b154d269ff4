"""Drivers that check the devices instead of trusting them (issue 9, "A controller that is checked")."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_drv_accel import NODES, stream
from test_drv_tach import feed_all, pulses

from whirlrig.base.errors import DeviceTimeout, ProtocolError
from whirlrig.drivers.accel import AccelAssembler, FrameBlock, encode_data_frame, encode_time_frame
from whirlrig.drivers.framing import encode_frame
from whirlrig.drivers.pwm import ControllerFault, parse_status
from whirlrig.drivers.tach import TachEstimator


def tick(devs, seconds, dt=0.02):
    for _ in range(int(round(seconds / dt))):
        devs.clock.sleep(dt)
        devs.poll()


def spun_up(devs, duty=40.0, seconds=3.0):
    devs.pwm.enable(True)
    devs.pwm.set_duty(duty)
    tick(devs, seconds)
    return devs


# ------------------------------------------------------------------------------------------- PWM

def test_duty_goes_down_at_once_and_up_along_the_slew_limit(sim_rig):
    devs = spun_up(sim_rig())
    assert devs.pwm.commanded_percent == pytest.approx(40.0)
    devs.pwm.set_duty(10.0)                                   # single quadrant: the motor coasts, no ramp
    assert devs.pwm.commanded_percent == 10.0 and devs.twin.pwm_fw.applied_duty == 10.0
    devs.pwm.set_duty(30.0)
    assert devs.pwm.commanded_percent < 11.0                  # up: slew-limited
    cmds = [s for s in devs.pwm.poll() if s.channel == "pwm.command"]
    assert cmds and cmds[-1].values[0] == devs.pwm.commanded_percent      # the driver records what it sent


def test_an_echo_that_is_not_the_command_is_a_controller_fault(sim_rig):
    devs = spun_up(sim_rig(), duty=20.0, seconds=1.5)
    devs.twin.faults.setpoint_bug(scale=1.5)                  # the controller applies (and echoes) 1.5 x
    with pytest.raises(ControllerFault, match="echoed duty '15.00' for DUTY,10.00"):
        devs.pwm.set_duty(10.0)
    assert "echoed duty" in devs.pwm.fault
    with pytest.raises(ControllerFault):                      # faulty: nothing but STOP is sent any more
        devs.pwm.enable(True)
    assert devs.pwm.stop() is True and not devs.twin.pwm_fw.enabled


def test_an_applied_duty_that_does_not_follow_is_a_controller_fault(sim_rig):
    devs = spun_up(sim_rig(), duty=20.0, seconds=1.5)
    devs.twin.faults.setpoint_bug(scale=1.5, echo_applied=False)    # lies in its ACK, STAT tells the truth
    devs.pwm.set_duty(12.0)
    t0 = devs.clock.now_ns()
    with pytest.raises(ControllerFault, match=r"applies 18.00 % .* commanded 12.00 %") as err:
        tick(devs, 2.0)
    held = (devs.clock.now_ns() - t0) / 1e9
    assert devs.pwm.follow_time_s <= held <= devs.pwm.follow_time_s + devs.pwm.status_period_s + 0.02
    assert "faulty" in str(err.value)


@pytest.mark.parametrize("fields,what", [
    (("12.00", "1", "nan", "1.2", "00", "5"), "telemetry"),
    (("12.00", "1", "24.0", "inf", "00", "5"), "telemetry"),
    (("12.00", "1", "24.0", "500.0", "00", "5"), "telemetry"),
    (("120.00", "1", "24.0", "1.2", "00", "5"), "out of range"),
    (("nan", "1", "24.0", "1.2", "00", "5"), "out of range"),
])
def test_telemetry_that_cannot_be_believed_is_a_fault(fields, what):
    with pytest.raises(ControllerFault, match=what):
        parse_status("pwm", fields, 0)


def test_asynchronous_retries_never_block_and_give_up_after_the_retries(sim_rig):
    devs = spun_up(sim_rig(), duty=20.0, seconds=1.5)
    pwm = devs.pwm
    pwm.asynchronous = True
    devs.twin.faults.controller_deaf(0.05)
    pwm.set_duty(10.0)                                        # unanswered: no exception, nothing confirmed
    assert pwm.commanded_percent == 20.0 and pwm.health().retries == 1
    devs.clock.sleep(0.06)
    pwm.poll()                                                # heard again: the pending DUTY goes through
    assert pwm.commanded_percent == 10.0
    devs.twin.faults.controller_deaf(10.0)
    for _ in range(pwm.retries):
        devs.clock.sleep(pwm.heartbeat_period_s)          # a heartbeat due at every poll
        assert pwm.poll() == []
    devs.clock.sleep(pwm.heartbeat_period_s)
    with pytest.raises(DeviceTimeout, match=f"unanswered after {pwm.retries + 1} attempts"):
        pwm.poll()


def test_an_unanswered_stop_is_repeated_with_its_own_number_and_executed_once(sim_rig):
    wire = sim_rig(backend="wire", seed=43)
    spun_up(wire, duty=20.0, seconds=1.0)
    pwm, em = wire.pwm, wire.wire.pwm
    pwm.asynchronous = True
    pwm.request_budget_s = 0.05
    n0 = em.executed
    em.faults.drop_replies = 1                                # executed, but the ACK is lost
    assert pwm.stop() is False                                # pending: the loop goes on
    wire.clock.sleep(0.02)                                    # the next tick
    assert pwm.stop() is True                                 # the same frame again: the stored reply
    assert em.duplicates == 1 and em.executed == n0 + 1 and not wire.twin.pwm_fw.enabled


def test_a_stale_ack_from_an_8_bit_wrap_ago_never_matches(sim_rig):
    wire = sim_rig(backend="wire", seed=44)
    pwm = wire.pwm
    nxt = pwm.client._seq + 1
    # what an 8-bit counter would have matched: the same number 256 requests ago, a stale 90 % duty
    wire.wire.pwm.port.write(encode_frame((nxt - 256) % (1 << 32), ("ACK", "STAT", "90.00", "1", "24.00", "1.00",
                                                                      "00", "1")))
    st = pwm.status()
    assert st.duty_percent == 0.0 and not st.enabled
    assert pwm.health().counters["stale_replies"] >= 1


def test_request_numbers_start_at_random_per_session(sim_rig):
    a, b = sim_rig(backend="wire", seed=45), sim_rig(backend="wire", seed=46)
    assert a.pwm.client._seq != b.pwm.client._seq          # a reply of another session cannot match


# ------------------------------------------------------------------------------------------- tachometer

def test_a_pulse_after_the_device_clock_is_rejected():
    est = TachEstimator(average_revs=2)
    ts = pulses(2000.0, 30)
    feed_all(est, ts)
    rpm = est.rpm
    assert est.feed(int(ts[-1] + 3.6e9), now_us=int(ts[-1] + 10_000)) is None     # stamped an hour ahead
    assert est.implausible == 1 and est.state == "ok" and est.rpm == rpm


def test_a_pulse_far_in_the_future_is_undone_within_a_few_revolutions():
    """No device clock to check it against: it gets in, then the real pulses prove it wrong."""
    est = TachEstimator(average_revs=2)
    ts = pulses(2000.0, 60)
    feed_all(est, ts[:30])
    est.feed(int(ts[29] + 3.6e9))                    # a CRC-valid pulse stamped an hour ahead
    assert est.state == "starting"
    got = [est.feed(int(t)) for t in ts[30:]]
    first_ok = next(i for i, r in enumerate(got) if r is not None)
    assert first_ok <= 2 * est.m                     # back within two revolutions (it was stuck for good)
    assert est.resyncs == 1 and est.state == "ok" and got[-1] == pytest.approx(2000.0, rel=1e-3)


def test_the_rest_bound_is_an_upper_bound_during_a_coast_down(sim_rig):
    devs = spun_up(sim_rig(), duty=30.0, seconds=6.0)
    assert devs.tach.reading().rpm_bound == pytest.approx(devs.twin.rpm, rel=2e-3)
    devs.pwm.stop()
    seen = []
    for _ in range(1500):                             # 30 s of coast-down
        tick(devs, 0.02)
        b, true = devs.tach.reading().rpm_bound, devs.twin.rpm
        if b is not None:
            seen.append((b, true))
            assert true <= b * 1.02 + 1.0, (b, true)  # never below the true speed (2 % = the estimate's lag)
    assert seen and seen[-1][0] < 60.0 and devs.twin.rpm == 0.0


def test_a_tach_lost_at_speed_proves_nothing(sim_rig):
    devs = spun_up(sim_rig(), duty=30.0, seconds=6.0)
    devs.twin.set_tach_signal(False)                  # the sensor's cable, not the rotor
    tick(devs, 20.0)
    rd = devs.tach.reading()
    assert rd.state == "lost" and rd.rpm is None and rd.rpm_bound is None
    assert devs.twin.rpm > 500.0


def test_a_silent_tach_device_proves_nothing(sim_rig):
    wire = sim_rig(backend="wire", seed=47)
    tick(wire, 1.0)
    assert wire.tach.reading().rpm_bound is not None and wire.tach.reading().rpm_bound < 60.0   # at rest
    wire.wire.tach.faults.silent = True
    tick(wire, 1.0)
    assert wire.tach.reading().rpm_bound is None


def test_duplicated_and_backward_tach_frames_are_counted_as_what_they_are(sim_rig):
    wire = spun_up(sim_rig(backend="wire", seed=48), duty=40.0, seconds=5.0)
    em = wire.wire.tach
    em.faults.duplicate_stream = 2
    tick(wire, 0.5)
    c = wire.tach.health().counters
    assert c["duplicate_frames"] == 2 and c.get("lost_frames", 0) == 0      # was: 2 x 255 lost frames
    em.faults.backward_stream = 1
    tick(wire, 0.5)
    c = wire.tach.health().counters
    assert c["backward_frames"] == 1 and c.get("lost_frames", 0) == 1       # its own number never came
    assert wire.tach.reading().state == "ok" and wire.tach.reading().rpm == pytest.approx(wire.twin.rpm, rel=2e-3)


# ------------------------------------------------------------------------------------------- CAN

def _frames(block: FrameBlock):
    return list(zip(block.ids.tolist(), [bytes(d) for d in block.data]))


def test_a_backward_can_counter_is_counted_not_read_as_a_255_sample_gap():
    asm = AccelAssembler(NODES, 500.0)
    frames = _frames(stream(20))
    frames.insert(30, (0x101, encode_data_frame(1, 7, 0, (1, 2, 3))[1]))        # node 1, counter 7 again
    asm.feed(FrameBlock.from_frames(frames))
    idx, _, _ = asm.emit()
    c = asm.counts
    assert c["backward_frames"] == 1 and c["lost_samples"] == 0
    assert np.array_equal(idx, np.arange(20))


def test_a_backward_sample_index_keeps_the_rows():
    asm = AccelAssembler(NODES, 500.0)
    asm.feed(stream(150))
    stale = FrameBlock.from_frames([encode_time_frame(1, 50, 5_000_000 + 50 * 2000)])   # index 50 again
    asm.feed(stale)
    asm.feed(stream(100, start=150, every=1000))
    idx, _, _ = asm.emit()
    assert asm.counts["backward_frames"] == 1
    assert np.array_equal(idx, np.arange(250))                  # nothing re-indexed, nothing dropped


# ------------------------------------------------------------------------------------------- tunnel

def test_a_pitot_reading_that_is_not_a_number_is_a_fault(sim_rig):
    devs = sim_rig()
    devs.twin.take_dp()
    devs.twin._dp.append((devs.clock.now_ns(), float("nan")))
    with pytest.raises(ProtocolError, match="pitot reading nan"):
        devs.tunnel.poll()
    assert math.isnan(float("nan"))
