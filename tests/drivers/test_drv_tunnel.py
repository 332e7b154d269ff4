"""Tunnel: density and pitot, the simulated first-order tunnel with turbulence, manual://."""

from __future__ import annotations

import math

import numpy as np
import pytest

from whirlrig.drivers.registry import open_device
from whirlrig.drivers.tunnel import air_density, pitot_dp, pitot_speed
from whirlrig.base.errors import DeviceTimeout


def test_density_and_pitot():
    assert air_density(101325.0, 288.15) == pytest.approx(1.225, abs=1e-3)     # Table 4.1
    assert pitot_speed(pitot_dp(11.4, 1.225), 1.225) == pytest.approx(11.4)
    assert pitot_speed(61.25, 1.225) == pytest.approx(10.0)
    assert pitot_speed(-0.3, 1.225) == 0.0
    assert pitot_speed(61.25, 1.225, coefficient=1.02) == pytest.approx(10.0 / math.sqrt(1.02))
    with pytest.raises(ValueError):
        air_density(0.0, 288.0)


def test_sim_tunnel_is_first_order_with_turbulence(sim_rig):
    devs = sim_rig(seed=11)
    tun = devs.tunnel
    tun.set_speed(10.0)
    tau = devs.twin.tunnel.tau
    devs.clock.sleep(tau)
    assert devs.twin.tunnel.v_mean == pytest.approx(10.0 * (1 - math.exp(-1.0)), rel=2e-3)
    devs.clock.sleep(8 * tau)
    tun.poll()
    speeds = []
    for _ in range(600):                                 # 60 s of 20 Hz pitot samples
        devs.clock.sleep(0.1)
        speeds += [s.values[0] for s in tun.poll()]
    v = np.asarray(speeds)
    assert v.mean() == pytest.approx(10.0, abs=0.01)
    # turbulence intensity 0.15 % (Table 5.1) plus a little pitot noise
    ti = v.std() / v.mean()
    assert 0.0013 < ti < 0.0019
    rd = tun.reading()
    assert rd.settled and rd.density_kg_m3 == pytest.approx(1.225, abs=1e-3)


def test_speed_limits_validate_like_the_tunnel(sim_rig):
    devs = sim_rig()
    with pytest.raises(ValueError, match="device 'tunnel'.*2.0-40.0"):
        devs.tunnel.set_speed(1.0)                       # below the minimum speed (Table 5.1)
    with pytest.raises(ValueError):
        devs.tunnel.set_speed(45.0)
    assert devs.tunnel.minimum_speed_m_s() == 2.0
    devs.tunnel.set_speed(0.0)                           # 0 stops


def test_wait_settled_and_timeout(sim_rig):
    devs = sim_rig()
    devs.tunnel.set_speed(8.0)
    with pytest.raises(DeviceTimeout, match="device 'tunnel'.*did not settle"):
        devs.tunnel.wait_settled(tolerance_m_s=0.05, timeout_s=5.0)
    t0 = devs.clock.now_s()
    rd = devs.tunnel.wait_settled(tolerance_m_s=0.05, hold_s=2.0, timeout_s=60.0)
    assert rd.settled and abs(rd.speed_m_s - 8.0) < 0.1
    # first order, tau = 4 s: within 0.05 m/s of 8 m/s after ~5 tau, the 2 s window included
    assert 5.0 < devs.clock.now_s() - t0 + 5.0 < 5.0 + 4.0 * 5.0


def test_manual_tunnel_prompts_and_waits_with_a_pitot(sim_rig, rig_with, rig):
    """manual://: the operator (a test function) turns the knob; the sim pitot measures."""
    devs = sim_rig()
    prompts = []

    def operator(text):
        prompts.append(text)
        v = float(text.split("to ")[1].split(" m/s")[0]) if "speed to" in text else 0.0
        devs.twin.tunnel.setpoint = v                   # the operator sets the tunnel
        return ""

    cfg = dict(rig.devices.tunnel.to_dict(), pitot_url="sim://", settle_hold_s=2.0)
    tun = open_device("tunnel", "manual://", cfg, devs.clock, devs.twin, name="tunnel", prompt=operator)
    try:
        tun.set_speed(9.0)
        assert "set the tunnel speed to 9.00 m/s" in prompts[0]
        rd = tun.wait_settled(tolerance_m_s=0.05, timeout_s=120.0)
        assert rd.settled and rd.speed_m_s == pytest.approx(9.0, abs=0.1)
    finally:
        tun.close()


def test_manual_tunnel_without_pitot_asks_for_the_speed(sim_rig):
    devs = sim_rig()
    answers = iter(["", "not a number", "7.02"])
    tun = open_device("tunnel", "manual://", {"settle_tolerance_m_s": 0.1}, devs.clock, None,
                      prompt=lambda text: next(answers))
    try:
        tun.set_speed(7.0)
        rd = tun.wait_settled(timeout_s=1.0)
        assert rd.speed_m_s == pytest.approx(7.02, abs=1e-6) and rd.settled
    finally:
        tun.close()
