"""The acquisition bus: fan-out, loss counting, a non-critical consumer, analysis windows, interlock figures."""

from __future__ import annotations

import numpy as np
import pytest

from whirlrig.base.bus import AcquisitionBus, SignalMonitor, WindowBuffer
from whirlrig.base.samples import Sample, SampleBatch

NAMES = ("pitch_acc_rad_s2", "yaw_acc_rad_s2")


def accel(k0, n=40, fs=2000.0, f=2.0, amp=1.0, seq=None):
    idx = np.arange(k0, k0 + n)
    t = (idx * 1e9 / fs).astype(np.int64)
    v = amp * np.column_stack([np.sin(2 * np.pi * f * t / 1e9), np.cos(2 * np.pi * f * t / 1e9)])
    return SampleBatch("accel", t, v, idx if seq is None else seq, NAMES)


def test_fan_out_in_order_to_every_consumer_and_by_channel():
    bus = AcquisitionBus()
    a, b, tach = [], [], []
    bus.subscribe(a.append, name="a")
    bus.subscribe(b.append, name="b")
    bus.subscribe(tach.append, name="tach", prefixes=("tach",))
    items = [accel(0), Sample("tach.rpm", 0, (2000.0,), 1), accel(40)]
    bus.publish_many(items)
    assert a == items and b == items and tach == [items[1]]
    st = bus.stats()
    assert st.published == {"accel": 80, "tach.rpm": 1} and st.total_lost == 0
    assert st.consumers["a"]["delivered"] == 81 and st.consumers["tach"]["delivered"] == 1
    with pytest.raises(ValueError):
        bus.subscribe(a.append, name="a")


def test_counter_gaps_count_as_lost_samples():
    bus = AcquisitionBus()
    bus.describe("accel", contiguous=True)
    bus.publish(accel(0))
    bus.publish(accel(45))                       # 5 samples missing between the batches
    seq = np.arange(85, 125)
    seq[10:] += 3                                # 3 missing inside a batch
    bus.publish(accel(85, seq=seq))
    assert bus.lost("accel") == 8 and bus.stats().gaps == {"accel": 8}
    bus.describe("tunnel", ("speed_m_s",), contiguous=True)
    bus.publish(Sample("tunnel", 0, (7.0,), 1))
    bus.publish(Sample("tunnel", 1, (7.0,), 3))
    assert bus.lost("tunnel") == 1 and bus.fields("tunnel", 1) == ("speed_m_s",)
    assert bus.fields("other", 2) == ("value_0", "value_1")
    bus.publish(SampleBatch("tach.rpm", np.array([0, 1]), np.ones((2, 1)), np.array([3, 9])))
    assert bus.lost("tach") == 0                 # not described contiguous: pulse counts may skip


def test_a_failing_non_critical_consumer_is_detached_a_critical_one_propagates():
    bus = AcquisitionBus()
    good = []

    def viewer(item):
        raise ConnectionError("viewer gone")

    bus.subscribe(viewer, name="live", critical=False, max_errors=3)
    bus.subscribe(good.append, name="recorder")
    for k in range(5):
        bus.publish(accel(40 * k))
    st = bus.stats().consumers
    assert st["live"]["errors"] == 3 and st["live"]["detached"] and "viewer gone" in st["live"]["last_error"]
    assert len(good) == 5
    bus.subscribe(lambda it: 1 / 0, name="critical")
    with pytest.raises(ZeroDivisionError):
        bus.publish(accel(200))


def test_window_buffer_returns_exact_windows_and_forgets_old_data():
    wb = WindowBuffer(horizon_s=2.0)
    for k in range(100):                          # 2 s of data at 2 kHz
        wb(accel(40 * k))
    t, v = wb.window("accel", int(0.5e9), int(1.0e9))
    assert t.size == 1000 and t[0] == int(0.5e9) and v.shape == (1000, 2)
    assert wb.names("accel") == NAMES
    for k in range(100, 250):
        wb(accel(40 * k))
    t, _ = wb.window("accel", 0, int(10e9))
    assert t[0] >= int((5.0 - 2.0 - 0.02) * 1e9)           # only the horizon is kept
    assert wb.window("none", 0, 1)[0].size == 0


def test_signal_monitor_rms_and_peak_in_the_whirl_band_ignore_rotor_lines():
    mon = SignalMonitor(window_s=1.0, band_hz=(0.5, 8.0))
    fs = 2000.0
    for k in range(250):                          # 5 s: a 2 Hz whirl of 1 rad/s2 plus a 100 Hz 3P line of 5 rad/s2
        idx = np.arange(40 * k, 40 * k + 40)
        t = (idx * 1e9 / fs).astype(np.int64)
        s = np.sin(2 * np.pi * 2.0 * t / 1e9) + 5.0 * np.sin(2 * np.pi * 100.0 * t / 1e9)
        mon(SampleBatch("accel", t, np.column_stack([s, 0.1 * s]), idx, NAMES))
    rms, peak = mon.figures()
    assert rms == pytest.approx(1 / np.sqrt(2), rel=0.05)           # the whirl only
    assert peak == pytest.approx(1.0, rel=0.08)
    assert mon.accel_last_ns == int(249 * 40 * 1e9 / fs + 39 * 1e9 / fs)
    broadband = SignalMonitor(window_s=1.0, band_hz=None)
    for k in range(50):
        broadband(accel(40 * k, amp=2.0))
    r, p = broadband.figures()
    assert r == pytest.approx(np.sqrt(2), rel=0.05) and p == pytest.approx(2.0, rel=0.02)
    assert SignalMonitor().figures() == (None, None)
    with pytest.raises(ValueError):
        SignalMonitor(band_hz=(5.0, 1.0))
