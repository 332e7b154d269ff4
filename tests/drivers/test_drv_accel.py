"""Accelerometer frames, calibration, geometry, counter gaps, time base; fuzzed decoder."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from whirlrig.drivers.accel import (G0, AccelAssembler, AccelGeometry, FrameBlock, NodeCalibration,
                                    encode_data_frame, encode_time_frame)

NODES = [NodeCalibration(1, 0.110, 8192.0, (10.0, -5.0, 3.0), (1.0, -1.0, 1.0)),
         NodeCalibration(2, 0.220, 4096.0, (0.0, 0.0, 0.0), (1.0, 1.0, -1.0))]


def stream(n, start=0, every=100, t0_us=5_000_000, period_us=2000.0, drop=(), nodes=NODES, raw=None):
    """Frames of ``n`` samples from each node: time frames every ``every`` samples."""
    frames = []
    for k in range(start, start + n):
        if k % every == 0:
            for nd in nodes:
                frames.append(encode_time_frame(nd.node_id, k, int(round(t0_us + k * period_us)) % (1 << 32)))
        for j, nd in enumerate(nodes):
            if (nd.node_id, k) in drop:
                continue
            r = raw(k, j) if raw else (k % 100, -k % 50, 7)
            frames.append(encode_data_frame(nd.node_id, k, 0, r))
    return FrameBlock.from_frames(frames)


def test_round_trip_counts_time_and_calibration():
    asm = AccelAssembler(NODES, 500.0)
    asm.feed(stream(300))
    idx, t_us, acc = asm.emit()
    assert np.array_equal(idx, np.arange(300))
    assert np.allclose(t_us, 5_000_000 + 2000.0 * idx)
    k = 123
    raw = np.array([k % 100, -k % 50, 7], float)
    want1 = np.array([1, -1, 1]) * (raw - [10, -5, 3]) * G0 / 8192.0
    want2 = np.array([1, 1, -1]) * raw * G0 / 4096.0
    assert np.allclose(acc[k, 0], want1) and np.allclose(acc[k, 1], want2)
    assert asm.counts["lost_samples"] == 0 and asm.counts["frames_bad"] == 0


def test_counter_gaps_are_lost_samples_and_rows_need_all_nodes():
    asm = AccelAssembler(NODES, 500.0)
    asm.feed(stream(400, drop={(1, 150), (1, 151), (2, 300)}))
    idx, _, _ = asm.emit()
    assert asm.counts["lost_samples"] == 3
    assert 150 not in idx and 151 not in idx and 300 not in idx and len(idx) >= 390


def test_long_gap_is_resolved_by_the_time_frame():
    asm = AccelAssembler(NODES, 500.0)
    a = stream(200)
    b = stream(300, start=600)               # 400 samples lost: more than the 8-bit counter can tell
    asm.feed(a)
    asm.feed(b)
    idx, t_us, _ = asm.emit()
    assert asm.counts["lost_samples"] == 2 * 400
    assert idx[-1] == 899 and np.allclose(t_us[-1], 5_000_000 + 2000.0 * 899)


def test_unsynced_duplicate_foreign_and_short_frames():
    asm = AccelAssembler(NODES, 500.0)
    pre = FrameBlock.from_frames([encode_data_frame(1, 0, 0, (1, 2, 3))])        # before any time frame
    asm.feed(pre)
    s = stream(10)
    frames = list(zip(s.ids.tolist(), [bytes(d) for d in s.data]))
    frames.insert(5, frames[4])                                                   # duplicate
    frames.append((0x7FF, b"\x01\x02"))                                           # another device
    frames.append((0x101, b"\x01\x02\x03"))                                       # truncated frame
    asm.feed(FrameBlock.from_frames(frames))
    asm.emit()
    c = asm.counts
    assert c["unsynced"] == 1 and c["frames_bad"] == 2 and c["foreign_frames"] == 1


def test_clock_period_measured_from_time_frames_and_wrap():
    asm = AccelAssembler(NODES, 500.0)
    t0 = (1 << 32) - 300_000                       # the node's 32-bit us clock wraps after 0.3 s
    asm.feed(stream(1000, t0_us=t0, period_us=2000.2))   # a crystal 100 ppm slow
    idx, t_us, _ = asm.emit()
    assert np.all(np.diff(t_us) > 0)
    assert t_us[-1] - t_us[0] == pytest.approx(999 * 2000.2, abs=2.0)


@pytest.mark.parametrize("fit", ["rotation_translation", "rotation"])
def test_geometry_recovers_pitch_and_yaw(fit):
    rng = np.random.default_rng(0)
    th_dd, ps_dd = rng.normal(size=50), rng.normal(size=50)
    r = np.array([0.110, 0.220])
    acc = np.zeros((50, 2, 3))
    acc[:, :, 2] = 9.81 + th_dd[:, None] * r + (0.3 if fit == "rotation_translation" else 0.0)  # + a translation
    acc[:, :, 1] = -ps_dd[:, None] * r
    g = AccelGeometry(r, fit=fit, gravity_m_s2=9.81)
    out = g.angular(acc)
    assert np.allclose(out[:, 0], th_dd) and np.allclose(out[:, 1], ps_dd)


def test_geometry_errors():
    with pytest.raises(ValueError, match="two different positions"):
        AccelGeometry([0.1, 0.1])
    with pytest.raises(ValueError, match="different"):
        AccelGeometry([0.1, 0.2], pitch_axis="y", yaw_axis="y")


@settings(max_examples=200, deadline=None)
@given(frames=st.lists(st.tuples(st.integers(0, 0x7FF), st.binary(min_size=0, max_size=8)), max_size=60))
def test_fuzz_decoder_never_raises(frames):
    asm = AccelAssembler(NODES, 500.0)
    asm.feed(FrameBlock.from_frames(frames))
    idx, t_us, acc = asm.emit()
    assert idx.shape[0] == t_us.shape[0] == acc.shape[0]
    assert np.all(np.isfinite(acc))


def test_sim_rows_fast_path_equals_the_frame_path(sim_rig, rig_with, rig):
    """The in-process fast path and the CAN frame encoding give the same samples."""
    out = {}
    for frames in (False, True):
        r = rig_with(rig, devices={"accel": {"url": "sim://?frames=1" if frames else "sim://"}})
        devs = sim_rig(r, backend="hardware", seed=4)    # hardware: the rig file's URLs (all sim://)
        devs.pwm.enable(True)
        devs.pwm.set_duty(35.0)
        batches = []
        for _ in range(150):
            devs.clock.sleep(0.02)
            batches += [b for b in devs.poll() if b.channel == "accel"]
        out[frames] = (np.concatenate([b.seq for b in batches]), np.concatenate([b.values for b in batches]),
                       np.concatenate([b.t_ns for b in batches]))
        devs.close()
    (i0, v0, t0), (i1, v1, t1) = out[False], out[True]
    common = np.intersect1d(i0, i1)
    assert len(common) > 1400
    a = np.searchsorted(i0, common)
    b = np.searchsorted(i1, common)
    assert np.allclose(v0[a], v1[b]) and np.array_equal(t0[a] - t0[a][0], t1[b] - t1[b][0])


def test_sim_accelerometers_see_the_tap(sim_rig):
    devs = sim_rig(seed=5)
    names = devs.accel.channels()
    assert names[:2] == ("pitch_acc_rad_s2", "yaw_acc_rad_s2") and "node2_z_m_s2" in names
    vals = []
    for i in range(200):
        if i == 100:
            devs.twin.tap(pitch_N_m_s=0.003)
        devs.clock.sleep(0.02)
        vals += [b.values for b in devs.poll() if b.channel == "accel"]
    v = np.concatenate(vals)
    assert v.shape == (2000, 8)                         # 500 Hz, 2 + 2 x 3 channels
    quiet, tapped = v[:900, 0], v[1000:1200, 0]
    assert np.std(quiet) < 0.1                          # noise: sqrt(2) 0.005 / 0.11 = 0.064 rad/s2
    assert np.max(np.abs(tapped)) > 1.0                 # 0.003 N.m.s / J ~ 0.14 rad/s at ~14 rad/s
    assert np.mean(v[:, 4]) == pytest.approx(9.81, abs=0.01)    # node 1 z: gravity


def test_rotor_vibration_at_1p_and_3p(sim_rig, rig_with, rig):
    """The twin's accelerometers carry the 1P (imbalance) and 3P (blade passage) lines."""
    r = rig_with(rig, sim={"accel": {"noise_m_s2": 0.001, "vibration_1p_m_s2": 0.02, "vibration_3p_m_s2": 0.01}})
    devs = sim_rig(r, seed=8)
    devs.pwm.enable(True)
    devs.pwm.set_duty(45.0)
    for _ in range(300):
        devs.clock.sleep(0.02)
        devs.poll()
    vals = []
    for _ in range(200):                               # 4 s at steady speed
        devs.clock.sleep(0.02)
        vals += [b.values for b in devs.poll() if b.channel == "accel"]
    z = np.concatenate(vals)[:, 4]                     # node 1, z
    f = np.fft.rfftfreq(len(z), 1 / 500.0)
    spec = np.abs(np.fft.rfft((z - z.mean()) * np.hanning(len(z))))
    f_rot = devs.twin.rpm / 60.0
    peak = f[np.argmax(spec * (f > 10))]
    assert abs(peak - f_rot) < 0.5                     # 1P dominates (~33 Hz at 2000 rpm)
    i3 = np.argmin(np.abs(f - 3 * f_rot))
    floor = np.median(spec[(f > 150) & (f < 240)])
    assert spec[i3 - 2:i3 + 3].max() > 20 * floor      # and a 3P line
