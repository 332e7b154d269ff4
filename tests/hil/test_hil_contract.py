"""One contract for every backend (STYLE.md: python-can's back2back tests).

The same assertions run on the in-process twin (``sim``) and on the wire-level emulators
(``wire``); with ``WHIRL_HW_RIG=path/to/rig.yaml`` they also run on the real rig
(``hardware``: the rig file's URLs; the motor turns at low duty, the tunnel stays off).
"""

from __future__ import annotations

import os

import numpy as np
import pytest

from whirlrig.drivers.api import (Accelerometers, DeviceHealth, SpeedController, Tachometer, Tunnel)
from whirlrig.drivers.rigset import open_rig_devices
from whirlrig.base.clock import SimClock
from whirlrig.base.config import load_rig
from whirlrig.base.errors import DeviceIOError

BACKENDS = ["sim", "wire"] + (["hardware"] if os.environ.get("WHIRL_HW_RIG") else [])


@pytest.fixture(params=BACKENDS)
def devs(request, rig, twin_model):
    if request.param == "hardware":
        d = open_rig_devices(load_rig(os.environ["WHIRL_HW_RIG"]), backend="hardware")
    else:
        d = open_rig_devices(rig, backend=request.param, seed=61, model=twin_model)
    yield d
    d.close()


def run(devs, seconds, dt=0.02):
    out = []
    for _ in range(int(round(seconds / dt))):
        devs.clock.sleep(dt)
        out += devs.poll()
    return out


def test_capabilities(devs):
    assert isinstance(devs.pwm, SpeedController)
    assert isinstance(devs.tach, Tachometer)
    assert isinstance(devs.accel, Accelerometers)
    assert isinstance(devs.tunnel, Tunnel)
    for name, d in devs.devices().items():
        h = d.health()
        assert isinstance(h, DeviceHealth) and h.name == name and h.connected


def test_lifecycle(devs):
    for d in devs.devices().values():
        d.open()                                   # already open: nothing happens
    devs.tach.close()
    devs.tach.close()
    with pytest.raises(DeviceIOError, match="device 'tach'.*not open"):
        devs.tach.poll()
    devs.tach.open()                               # can be opened again
    assert devs.tach.health().connected


def test_speed_controller_contract(devs):
    pwm = devs.pwm
    st = pwm.status()
    assert st.enabled is False and st.duty_percent == 0.0
    pwm.enable(True)
    pwm.set_duty(20.0)
    run(devs, 0.5)
    assert 0.0 < pwm.commanded_percent < 20.0      # slew-limited
    run(devs, 1.5)
    st = pwm.status()
    assert st.enabled and st.duty_percent == pytest.approx(20.0)
    assert st.supply_V is not None and st.supply_V > 10.0
    with pytest.raises(ValueError):
        pwm.set_duty(101.0)
    pwm.stop()
    st = pwm.status()
    assert st.enabled is False and st.duty_percent == 0.0


def test_tachometer_contract(devs):
    run(devs, 0.5)
    assert devs.tach.reading().state == "lost" and devs.tach.reading().rpm is None   # rotor at rest
    devs.pwm.enable(True)
    devs.pwm.set_duty(25.0)
    samples = run(devs, 5.0)
    rd = devs.tach.reading()
    assert rd.state == "ok" and rd.rpm > 300.0
    batches = [s for s in samples if getattr(s, "channel", "") == "tach.rpm"]
    assert batches and batches[-1].names == ("rotor_speed_rpm",)
    t = np.concatenate([b.t_ns for b in batches])
    assert np.all(np.diff(t) > 0)
    if devs.twin is not None:
        assert rd.rpm == pytest.approx(devs.twin.rpm, rel=2e-3)


def test_accelerometer_contract(devs):
    samples = [s for s in run(devs, 1.0) if getattr(s, "channel", "") == "accel"]
    names = devs.accel.channels()
    assert names[:2] == ("pitch_acc_rad_s2", "yaw_acc_rad_s2")
    v = np.concatenate([s.values for s in samples])
    seq = np.concatenate([s.seq for s in samples])
    t = np.concatenate([s.t_ns for s in samples])
    assert v.shape[1] == len(names) and abs(len(seq) - 500) <= 10
    assert np.all(np.diff(seq) == 1) and np.allclose(np.diff(t), 2e6, rtol=1e-3)
    assert np.all(np.abs(v[:, 0]) < 5.0)           # at rest: noise only


def test_tunnel_contract(devs):
    tun = devs.tunnel
    with pytest.raises(ValueError, match="device 'tunnel'"):
        tun.set_speed(tun.minimum_speed_m_s() / 2)
    if not isinstance(devs.clock, SimClock):
        pytest.skip("the real tunnel is not run by the contract test")
    tun.set_speed(5.0)
    rd = tun.wait_settled(tolerance_m_s=0.1, hold_s=1.0, timeout_s=60.0)
    assert rd.settled and rd.speed_m_s == pytest.approx(5.0, abs=0.15) and rd.setpoint_m_s == 5.0


def test_watchdog_contract(devs):
    devs.pwm.enable(True)
    devs.pwm.set_duty(15.0)
    run(devs, 1.0)
    devs.clock.sleep(devs.pwm.heartbeat_timeout_s + 0.2)     # the host goes silent
    st = devs.pwm.status()
    assert st.heartbeat_ok is False and st.enabled is False and st.duty_percent == 0.0
