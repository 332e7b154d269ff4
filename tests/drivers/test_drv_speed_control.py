"""PI rotor-speed control on the simulated rig: 2000 rpm within +-0.5 %, bounded settling, tach loss."""

from __future__ import annotations

import numpy as np
import pytest

from whirlrig.drivers.speed_control import DutyMap, RotorSpeedControl, duty_map_from_motor

TARGET = 2000.0


def spin(devs, seconds, pi, dt=0.02):
    t, rpm, duty = [], [], []
    for _ in range(int(round(seconds / dt))):
        devs.clock.sleep(dt)
        devs.poll()
        st = pi.update()
        t.append(devs.clock.now_s())
        rpm.append(devs.twin.rpm)               # the true rotor speed
        duty.append(st.duty_percent)
    return np.asarray(t), np.asarray(rpm), np.asarray(duty)


def settling_time(t, rpm, t0, band=0.005):
    outside = np.nonzero(np.abs(rpm / TARGET - 1.0) > band)[0]
    return (t[outside[-1] + 1] if outside.size else t[0]) - t0


@pytest.mark.parametrize("v_tunnel, feedforward", [(0.0, True), (0.0, False), (10.0, True)])
def test_pi_holds_2000_rpm(sim_rig, v_tunnel, feedforward):
    devs = sim_rig(seed=21)
    ff = duty_map_from_motor(devs.twin.motor_constants, 24.0) if feedforward else None
    pi = RotorSpeedControl(devs.pwm, devs.tach, devs.clock, feedforward=ff)
    if v_tunnel:
        devs.tunnel.set_speed(v_tunnel)
        devs.clock.sleep(30.0)                  # tunnel settled before the rotor starts
        devs.poll()
    t0 = devs.clock.now_s()
    pi.start(TARGET)
    t, rpm, duty = spin(devs, 40.0, pi)
    ts = settling_time(t, rpm, t0)
    steady = rpm[t - t0 > 20.0]
    err = steady / TARGET - 1.0
    print(f"\nPI V={v_tunnel} m/s ff={feedforward}: settling {ts:.2f} s, steady max |err| "
          f"{100 * np.max(np.abs(err)):.3f} %, rms {100 * np.sqrt(np.mean(err**2)):.3f} %, duty {duty[-1]:.1f} %")
    assert np.max(np.abs(err)) < 0.005
    assert ts < 10.0
    assert pi.status().state == "running"


def test_pi_follows_tunnel_speed_changes(sim_rig):
    devs = sim_rig(seed=22)
    ff = duty_map_from_motor(devs.twin.motor_constants, 24.0)
    pi = RotorSpeedControl(devs.pwm, devs.tach, devs.clock, feedforward=ff)
    pi.start(TARGET)
    spin(devs, 10.0, pi)
    devs.tunnel.set_speed(12.0)                 # the torque falls from 0.193 to 0.09 N.m (Table D.2)
    t, rpm, _ = spin(devs, 30.0, pi)
    err = np.abs(rpm / TARGET - 1.0)
    assert np.max(err) < 0.01                   # transient while the tunnel speeds up (tau = 4 s)
    assert np.max(err[t - t[0] > 20.0]) < 0.005


def test_tach_loss_ramps_down_and_reports(sim_rig):
    devs = sim_rig(seed=23)
    pi = RotorSpeedControl(devs.pwm, devs.tach, devs.clock, loss_ramp_percent_s=20.0,
                           feedforward=duty_map_from_motor(devs.twin.motor_constants, 24.0))
    pi.start(TARGET)
    spin(devs, 10.0, pi)
    d0 = devs.pwm.commanded_percent
    devs.twin.set_tach_signal(False)            # sensor unplugged while running
    t, rpm, duty = spin(devs, 0.2, pi)
    assert pi.status().state == "tach_lost" and pi.status().rpm is None
    t, rpm, duty = spin(devs, 5.0, pi)
    assert np.all(np.diff(duty) <= 1e-9)        # never holds or raises the duty blind
    assert duty[-1] == 0.0 and not devs.twin.pwm_fw.enabled
    assert d0 / 20.0 < 5.0                      # it got to 0 at the ramp rate within the window
    devs.twin.set_tach_signal(True)
    spin(devs, 2.0, pi)
    assert pi.status().state == "tach_lost"     # stays tripped until restarted


def test_startup_without_tach_times_out(sim_rig):
    devs = sim_rig(seed=24)
    devs.twin.set_tach_signal(False)
    pi = RotorSpeedControl(devs.pwm, devs.tach, devs.clock, startup_timeout_s=3.0)
    pi.start(TARGET)
    spin(devs, 3.5, pi)
    assert pi.status().state == "tach_lost"
    spin(devs, 5.0, pi)
    assert devs.twin.pwm_fw.applied_duty == 0.0


def test_duty_map_and_argument_checks(sim_rig):
    m = DutyMap([0, 1000, 2000], [0, 20, 45])
    assert m(1500) == pytest.approx(32.5)
    with pytest.raises(ValueError):
        DutyMap([0, 0], [1, 2])
    devs = sim_rig()
    with pytest.raises(ValueError):
        RotorSpeedControl(devs.pwm, devs.tach, devs.clock, duty_min_percent=50, duty_max_percent=40)
    with pytest.raises(ValueError):
        RotorSpeedControl(devs.pwm, devs.tach, devs.clock).start(-5.0)
