"""Hardware in the loop on python-can's virtual bus: the real CAN accelerometer driver against
the emulated nodes (unique channel per test), lost frames, error frames, bus-off, Notifier errors."""

from __future__ import annotations

import can
import numpy as np
import pytest

from whirlrig.drivers.registry import open_device
from whirlrig.base.errors import DeviceIOError, DeviceTimeout


def collect(devs, seconds, dt=0.02):
    out = []
    for _ in range(int(round(seconds / dt))):
        devs.clock.sleep(dt)
        out += [s for s in devs.poll() if getattr(s, "channel", "") == "accel"]
    return out


@pytest.fixture
def wire(sim_rig):
    return sim_rig(backend="wire", seed=51)


def test_accelerometers_over_virtual_can(wire):
    assert type(wire.accel).__name__ == "CanAccelerometers" and wire.urls["accel"].startswith("can://virtual/whirl-")
    wire.twin.tap(pitch_N_m_s=0.003)
    b = collect(wire, 2.0)
    seq = np.concatenate([x.seq for x in b])
    t = np.concatenate([x.t_ns for x in b])
    v = np.concatenate([x.values for x in b])
    assert np.array_equal(seq, np.arange(seq[0], seq[0] + len(seq)))
    assert np.allclose(np.diff(t), 2_000_000)                 # device time, 500 Hz
    assert len(seq) >= 990 and np.max(np.abs(v[:, 0])) > 1.0
    h = wire.accel.health()
    assert h.lost_samples == 0 and h.frames_bad == 0 and h.error_frames == 0


def test_lost_frames_are_counted(wire):
    wire.wire.can.drop_every = 97
    b = collect(wire, 2.0)
    seq = np.concatenate([x.seq for x in b])
    h = wire.accel.health()
    assert h.lost_samples == wire.wire.can.dropped > 10
    assert len(seq) >= 1000 - 2 * wire.wire.can.dropped
    assert np.all(np.diff(seq) >= 1)


def test_error_frames_and_bus_off_are_surfaced(wire):
    collect(wire, 0.2)
    wire.wire.can.send_error_frame()
    collect(wire, 0.1)
    assert wire.accel.health().error_frames == 1            # counted, the stream goes on
    wire.wire.can.send_error_frame(busoff=True)
    wire.clock.sleep(0.02)
    with pytest.raises(DeviceIOError, match="device 'accel'.*bus-off"):
        wire.accel.poll()
    assert wire.accel.health().state == "bus_off"
    b = collect(wire, 0.5)                                   # the next poll re-opens the bus
    assert wire.accel.health().reconnects == 1 and sum(len(x) for x in b) > 100


def test_foreign_and_malformed_frames(wire):
    wire.wire.can.send_raw(0x7E0, b"\x01\x02")               # another device on the bus
    wire.wire.can.send_raw(0x101, b"\x01\x02\x03")           # truncated accelerometer frame
    wire.wire.can.send_raw(0x18FF0001, b"\x00" * 8, extended=True)
    b = collect(wire, 0.5)
    h = wire.accel.health()
    assert h.frames_bad == 1 and h.counters["foreign_frames"] == 2 and sum(len(x) for x in b) > 200


def test_silent_node_times_out(wire):
    collect(wire, 0.2)
    wire.wire.can.silent = True
    with pytest.raises(DeviceTimeout, match="device 'accel'.*no frames"):
        collect(wire, 1.0)
    wire.wire.can.silent = False
    assert sum(len(x) for x in collect(wire, 0.5)) > 100     # resumes


def test_notifier_reader_handles_errors(sim_rig, rig):
    """reader=notifier: python-can's Notifier thread; an exception in it reaches on_error and is
    raised by the next poll (instead of silently stopping the thread)."""
    devs = sim_rig(backend="wire", seed=52)
    url = devs.urls["accel"] + "?reader=notifier"
    acc = open_device("accel", url, rig.devices.accel, devs.clock, name="accel2")
    try:
        devs.clock.sleep(0.1)
        assert acc.listener.received.wait(timeout=2.0)       # frames arrive in the Notifier thread
        bus = acc.bus
        calls = {"n": 0}
        real_recv = bus.recv

        def failing_recv(timeout=None):
            calls["n"] += 1
            if calls["n"] == 1:
                raise can.CanOperationError("simulated interface failure")
            return real_recv(timeout)

        acc.listener.received.clear()
        bus.recv = failing_recv
        deadline = 200
        while acc.listener.error is None and deadline:
            acc.listener.received.wait(timeout=0.05)
            deadline -= 1
        with pytest.raises(DeviceIOError, match="accel2.*simulated interface failure"):
            acc.poll()
        devs.clock.sleep(0.1)
        acc.poll()                                           # re-opened
        assert acc.health().reconnects == 1
    finally:
        acc.close()
