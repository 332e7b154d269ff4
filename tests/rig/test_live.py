"""The rerun live view, headless: an .rrd file with the time series, the campaign charts and the blueprint."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from whirlrig.procedures.commands import Assessment, ModeEstimate, PredictedMode, PredictionSummary
from whirlrig.procedures.events import Event, EventKind
from whirlrig.base.bus import AcquisitionBus
from whirlrig.rig.live import LiveView, _ticks, blueprint
from whirlrig.base.samples import Sample, SampleBatch


def prediction():
    v = np.linspace(6.0, 14.0, 41)
    return PredictionSummary(2000.0, 11.4, "backward",
                             (PredictedMode("backward", v, 1.74 + 0.06 * (v - 7), 0.012 * (11.4 - v) / 4.4),
                              PredictedMode("forward", v, np.full_like(v, 3.6), np.full_like(v, 0.02))))


def _rerun(*args):
    env = dict(os.environ, RERUN_ANALYTICS="false")
    return subprocess.run([sys.executable, "-m", "rerun", *args], capture_output=True, text=True, env=env, timeout=120)


def test_headless_rrd_stream_is_written_and_readable(tmp_path):
    path = tmp_path / "run.rrd"
    bus = AcquisitionBus()
    bus.describe("tach.rpm", ("rotor_speed_rpm",))
    bus.describe("tunnel", ("speed_m_s", "setpoint_m_s"))
    live = LiveView.to_rrd(path, fields=bus.fields)
    bus.subscribe(live, name="live", critical=False)
    for k in range(100):                                      # 2 s at 2 kHz
        idx = np.arange(40 * k, 40 * k + 40)
        t = (idx * 500_000).astype(np.int64)
        bus.publish(SampleBatch("accel", t, np.column_stack([np.sin(t / 1e8), np.cos(t / 1e8), t * 0.0]), idx,
                                ("pitch_acc_rad_s2", "yaw_acc_rad_s2", "node1_z_m_s2")))
        bus.publish(Sample("tach.rpm", int(t[0]), (2000.0,), k))
        bus.publish(Sample("tunnel", int(t[0]), (9.0, 9.0), k))
    live.on_event(Event(0, EventKind.TRANSITION, "SPIN_UP", -1, "PREFLIGHT -> SPIN_UP", {"from": "PREFLIGHT", "to": "SPIN_UP"}))
    live.on_event(Event(10, EventKind.INTERLOCK, "SAFE", 3, "interlock 'damping' tripped", {}))
    live.set_prediction(prediction())
    for i, v in enumerate((8.0, 9.0, 10.0)):
        live.add_assessment(Assessment(i + 1, i, v, 2000.0, 0, 1,
                                       (ModeEstimate("backward", 1.8 + 0.06 * (v - 8), 0.012 * (11.4 - v) / 4.4, 0.01, 0.001),
                                        ModeEstimate("forward", 3.6, 0.02, 0.01, 0.002)), 11.3, (11.0, 11.6)))
    live.close()
    live.close()                                              # safe twice
    assert bus.stats().consumers["live"]["errors"] == 0
    data = path.read_bytes()
    assert data[:4] == b"RRF2" and len(data) > 20_000
    assert live.samples == 100 * 40 + 200 and live.points["backward"][-1][0] == 10.0
    if shutil.which("rerun") is None and _rerun("--version").returncode != 0:  # pragma: no cover
        pytest.skip("rerun CLI not available")
    ver = _rerun("rrd", "verify", str(path))
    assert ver.returncode == 0, ver.stderr
    out = _rerun("rrd", "print", str(path)).stdout
    for entity in ("/timeseries/accel/pitch_acc_rad_s2", "/timeseries/accel_raw/node1_z_m_s2", "/timeseries/tach/rpm",
                   "/procedure/state", "/campaign/damping/measured/backward", "/campaign/damping/predicted/backward",
                   "/campaign/frequency/v_crit_extrapolated", "/campaign/damping/v_crit_predicted"):
        assert entity in out, f"{entity} missing from the stream"
    assert "Blueprint" in out


def test_blueprint_and_ticks():
    bp = blueprint()
    assert bp is not None
    assert _ticks(6.0, 14.0) == [6.0, 7.0, 8.0, 9.0, 10.0, 11.0, 12.0, 13.0, 14.0] or _ticks(6.0, 14.0)[0] == 6.0
    assert _ticks(-1.0, 4.0)[0] == -1.0 and _ticks(1.0, 1.0) == [1.0]
