"""Tachometer: rpm over whole revolutions, glitches, gaps, signal loss, counter wrap, accuracy."""

from __future__ import annotations

import numpy as np
import pytest

from whirlrig.drivers.tach import U32, TachEstimator


def pulses(rpm, n, spacing_deg=(0.0, 1.5, -1.0), jitter_us=0.0, t0_us=1_000_000, seed=0):
    """Pulse times [us] of three magnets at constant speed, with spacing errors and jitter."""
    rng = np.random.default_rng(seed)
    T_rev = 60e6 / rpm
    k = np.arange(n)
    rev, j = divmod(k, 3)
    ang = rev * 360.0 + j * 120.0 + np.asarray(spacing_deg)[j]
    t = t0_us + ang / 360.0 * T_rev + rng.normal(0.0, jitter_us, n)
    return np.rint(t).astype(np.int64)


def feed_all(est, ts):
    return [r for r in (est.feed(t) for t in ts) if r is not None]


def test_whole_revolutions_cancel_magnet_spacing():
    est = TachEstimator(average_revs=1)
    r = feed_all(est, pulses(2000.0, 60, spacing_deg=(0.0, 3.0, -2.0)))
    assert est.state == "ok"
    assert np.max(np.abs(np.asarray(r) / 2000.0 - 1.0)) < 2e-5      # only the 1 us rounding
    # the single-interval rate carries the spacing error (the reason for whole revolutions)
    t = pulses(2000.0, 4, spacing_deg=(0.0, 3.0, -2.0))
    assert abs(60e6 / (3 * (t[1] - t[0])) / 2000.0 - 1.0) > 0.02


def test_rpm_accuracy_with_jitter_and_spacing_error():
    """0.1 % target: 20 us jitter, 1.5 and -1 deg spacing errors, 2000 rpm, 4 revolutions."""
    est = TachEstimator(average_revs=4)
    r = np.asarray(feed_all(est, pulses(2000.0, 3000, jitter_us=20.0, seed=3)))
    err = r[20:] / 2000.0 - 1.0
    assert np.max(np.abs(err)) < 1e-3
    assert np.sqrt(np.mean(err**2)) < 0.35e-3


def test_starting_state_and_no_stale_rpm():
    est = TachEstimator(average_revs=2)
    ts = pulses(1500.0, 10)
    assert est.feed(ts[0]) is None and est.state == "starting"
    for t in ts[1:3]:
        assert est.feed(t) is None and est.rpm is None
    assert est.feed(ts[3]) == pytest.approx(1500.0, rel=1e-4)   # one revolution is enough to start


def test_glitch_is_rejected_and_counted():
    est = TachEstimator(average_revs=2)
    ts = list(pulses(2000.0, 30))
    clean = feed_all(TachEstimator(average_revs=2), ts)
    glitched = ts[:20] + [ts[19] + 1500] + ts[20:]        # a spurious pulse 1.5 ms after a real one
    r = feed_all(est, glitched)
    assert est.glitches == 1
    assert r == pytest.approx(clean, rel=1e-12)


def test_missing_pulse_restarts_the_window():
    est = TachEstimator(average_revs=2)
    ts = list(pulses(2000.0, 40))
    r = feed_all(est, ts[:20] + ts[21:])
    assert est.gaps == 1
    assert np.max(np.abs(np.asarray(r) / 2000.0 - 1.0)) < 2e-5   # no estimate spans the gap


def test_signal_loss_is_an_explicit_state():
    est = TachEstimator(average_revs=2, loss_periods=4.0)
    ts = pulses(2000.0, 30)
    feed_all(est, ts)
    T = 60e6 / 2000.0 / 3
    assert est.check(int(ts[-1] + 3 * T)) == "ok"
    assert est.check(int(ts[-1] + 4.5 * T)) == "lost"
    assert est.rpm is None and est.losses == 1
    # pulses come back: starting, then ok again
    later = pulses(2000.0, 8, t0_us=int(ts[-1] + 1e6))
    feed_all(est, later)
    assert est.state == "ok"


def test_lost_before_any_pulse():
    est = TachEstimator(min_rpm=150.0)
    assert est.check(0) == "starting"
    assert est.check(int(60e6 / (150 * 3)) + 10) == "lost"


def test_rpm_accuracy_on_the_simulated_tachometer(sim_rig, rig_with, rig):
    """The whole chain on the twin (pulse generation, 32-bit device counter, unwrap) at a fixed
    duty, tunnel off: the tach reading against the twin's true rotor speed."""
    devs = sim_rig(rig_with(rig, sim={"tach": {"jitter_s": 20e-6, "spacing_error_deg": [0.0, 1.5, -1.0]}}), seed=7)
    devs.twin.tach_offset_us = U32 - 3_000_000          # the device counter wraps 3 s into the run
    devs.pwm.enable(True)
    devs.pwm.set_duty(40.0)
    errs = []
    for i in range(600):                                # 12 s
        devs.clock.sleep(0.02)
        devs.poll()
        rd = devs.tach.reading()
        if i > 300:
            assert rd.state == "ok"
            errs.append(rd.rpm / devs.twin.rpm - 1.0)
    assert devs.twin.rpm > 1500.0
    assert np.max(np.abs(errs)) < 1e-3
    assert devs.tach.health().counters["glitches"] == 0


def test_simulated_glitches_and_unplugged_sensor(sim_rig, rig_with, rig):
    devs = sim_rig(rig_with(rig, sim={"tach": {"glitch_rate_hz": 2.0}}), seed=2)
    devs.pwm.enable(True)
    devs.pwm.set_duty(40.0)
    for _ in range(500):
        devs.clock.sleep(0.02)
        devs.poll()
    h = devs.tach.health()
    assert h.counters["glitches"] >= 5
    rd = devs.tach.reading()
    assert rd.state == "ok" and rd.rpm == pytest.approx(devs.twin.rpm, rel=2e-3)
    devs.twin.set_tach_signal(False)
    for _ in range(5):
        devs.clock.sleep(0.02)
        devs.poll()
    rd = devs.tach.reading()
    assert rd.state == "lost" and rd.rpm is None


def test_locked_at_half_rate_resynchronises():
    """An estimate that holds every other pulse (after a fast spin-up) must not stay there."""
    est = TachEstimator(average_revs=2)
    slow = pulses(1000.0, 9)
    feed_all(est, slow)
    assert est.rpm == pytest.approx(1000.0, rel=1e-4)
    fast = pulses(2000.0, 60, t0_us=int(slow[-1]) + 10_000)   # the speed doubled at once
    r = feed_all(est, fast)
    assert est.resyncs >= 1
    assert r[-1] == pytest.approx(2000.0, rel=1e-4)
