"""PWM speed controller: slew limit, heartbeat watchdog, safe stop, status, validation."""

from __future__ import annotations

import pytest

from whirlrig.drivers.framing import Nak
from whirlrig.drivers.sim.firmware import PwmFirmware
from whirlrig.base.errors import DeviceInitError


def tick(devs, seconds, dt=0.02):
    for _ in range(int(round(seconds / dt))):
        devs.clock.sleep(dt)
        devs.poll()


def test_open_identifies_and_leaves_the_output_off(sim_rig):
    devs = sim_rig()
    assert devs.pwm.identity[0] == "WHIRL-PWM"
    st = devs.pwm.status()
    assert (st.duty_percent, st.enabled, st.heartbeat_ok) == (0.0, False, True)
    assert st.supply_V == pytest.approx(24.0, abs=0.01)
    assert devs.twin.pwm_fw.watchdog_ns == 1_000_000_000      # CFG,HBTO from the rig file


def test_slew_rate_limit(sim_rig):
    devs = sim_rig()
    pwm = devs.pwm
    pwm.enable(True)
    pwm.set_duty(60.0)
    assert pwm.commanded_percent == 0.0                 # nothing jumps
    tick(devs, 1.0)
    assert pwm.commanded_percent == pytest.approx(20.0, abs=0.5)   # 20 %/s
    assert devs.twin.pwm_fw.applied_duty == pytest.approx(pwm.commanded_percent, abs=0.01)
    tick(devs, 2.5)
    assert pwm.commanded_percent == 60.0
    st = pwm.status()
    assert st.duty_percent == 60.0 and st.target_percent == 60.0
    assert st.current_A > 1.0                           # the motor draws current


def test_no_ramp_while_disabled_and_enable_starts_from_zero(sim_rig):
    devs = sim_rig()
    devs.pwm.set_duty(50.0)
    tick(devs, 1.0)
    assert devs.pwm.commanded_percent == 0.0 and devs.twin.pwm_fw.applied_duty == 0.0
    devs.pwm.enable(True)
    tick(devs, 0.5)
    assert devs.pwm.commanded_percent == pytest.approx(10.0, abs=0.5)


def test_stop_bypasses_the_slew_limit(sim_rig):
    devs = sim_rig()
    devs.pwm.enable(True)
    devs.pwm.set_duty(40.0)
    tick(devs, 2.5)
    devs.pwm.stop()
    assert devs.twin.pwm_fw.applied_duty == 0.0 and not devs.twin.pwm_fw.enabled
    assert devs.pwm.status().enabled is False


def test_heartbeat_watchdog_drops_the_pwm_when_the_host_is_silent(sim_rig):
    devs = sim_rig()
    devs.pwm.enable(True)
    devs.pwm.set_duty(40.0)
    tick(devs, 3.0)
    tick(devs, 5.0)                                     # polling: heartbeats keep it alive
    assert devs.twin.pwm_fw.applied_duty == 40.0
    fw = devs.twin.pwm_fw
    t_last = fw.last_rx_ns                              # the host's last frame
    while fw.enabled:                                   # host silent: no poll, no frame
        devs.clock.sleep(0.01)
        assert devs.clock.now_ns() - t_last < 1.2e9
    trip_s = (devs.clock.now_ns() - t_last) / 1e9
    assert 1.0 <= trip_s <= 1.0 + 0.012                # heartbeat_timeout_s = 1 s, 2 ms physics step
    assert fw.applied_duty == 0.0
    st = devs.pwm.status()
    assert st.heartbeat_ok is False and devs.pwm.health().state == "watchdog"
    assert devs.pwm.enabled is False                    # the driver follows the controller
    devs.pwm.enable(True)                               # only an explicit enable clears the latch
    assert devs.pwm.status().heartbeat_ok is True


def test_duty_validation_names_the_device(sim_rig):
    devs = sim_rig()
    with pytest.raises(ValueError, match="device 'pwm'.*0-100"):
        devs.pwm.set_duty(120.0)
    with pytest.raises(ValueError, match="max_duty_percent"):
        devs.pwm.set_duty(95.0)


def test_firmware_validates_like_hardware():
    fw = PwmFirmware()
    assert fw.handle(("DUTY", "101"), 0) == ("NAK", "RANGE", "duty 0-100")
    assert fw.handle(("DUTY", "abc"), 0) == ("NAK", "SYNTAX")
    assert fw.handle(("CFG", "HBTO", "20"), 0)[:2] == ("NAK", "RANGE")
    assert fw.handle(("FLY",), 0) == ("NAK", "UNK")
    assert fw.handle(("EN", "1"), 0) == ("ACK", "EN")
    fw.motor_current_A = 35.0
    fw.tick(1)
    assert not fw.enabled and fw.flags() & 0x02        # overcurrent trip (Table 5.4: 30 A)


def test_nak_surfaces_as_protocol_error(sim_rig):
    devs = sim_rig()
    with pytest.raises(Nak, match="device 'pwm'.*NAK RANGE"):
        devs.pwm._request("CFG", "HBTO", "5")


def test_bad_heartbeat_settings(sim_rig, rig_with, rig):
    r = rig_with(rig, devices={"pwm": {"heartbeat_period_s": 1.5, "heartbeat_timeout_s": 1.0}})
    with pytest.raises(DeviceInitError, match="heartbeat_period_s"):
        sim_rig(r)
