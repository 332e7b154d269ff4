"""The rerun live view: a batched headless .rrd stream read back, a link whose every operation is
bounded (watchdog on simulated wall time), and ``whirl run --viewer`` in a real subprocess with a
viewer that dies or never answers: the run ends SAFE on time and the process exits."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from whirlrig.base.bus import AcquisitionBus
from whirlrig.base.clock import SimClock
from whirlrig.base.samples import Sample, SampleBatch
from whirlrig.procedures.commands import Assessment, ModeEstimate, PredictedMode, PredictionSummary
from whirlrig.procedures.events import Event, EventKind, EventLevel
from whirlrig.rig.live import LiveView, _ticks, blueprint, read_rrd_series, series_entity
from whirlrig.rig.live_link import RerunLink
from whirlrig.rig.recording import RecordingReader


def prediction():
    v = np.linspace(6.0, 14.0, 41)
    return PredictionSummary(2000.0, 11.4, "backward",
                             (PredictedMode("backward", v, 1.74 + 0.06 * (v - 7), 0.012 * (11.4 - v) / 4.4),
                              PredictedMode("forward", v, np.full_like(v, 3.6), np.full_like(v, 0.02))))


def _rerun(*args):
    env = dict(os.environ, RERUN_ANALYTICS="false")
    return subprocess.run([sys.executable, "-m", "rerun", *args], capture_output=True, text=True, env=env, timeout=120)


def test_headless_rrd_stream_is_batched_written_and_read_back(tmp_path):
    path = tmp_path / "run.rrd"
    bus = AcquisitionBus()
    bus.describe("tach.rpm", ("rotor_speed_rpm",))
    bus.describe("tunnel", ("speed_m_s", "setpoint_m_s"))
    live = LiveView.to_rrd(path, fields=bus.fields, units={"rad_s2", "m_s2", "rpm", "m_s"})
    bus.subscribe(live, name="live", critical=False)
    names = ("pitch_acc_rad_s2", "yaw_acc_rad_s2", "node1_z_m_s2")
    for k in range(100):                                      # 2 s at 2 kHz
        idx = np.arange(40 * k, 40 * k + 40)
        t = (idx * 500_000).astype(np.int64)
        bus.publish(SampleBatch("accel", t, np.column_stack([np.sin(t / 1e8), np.cos(t / 1e8), t * 0.0]), idx, names))
        bus.publish(Sample("tach.rpm", int(t[0]), (2000.0,), k))
        bus.publish(Sample("tunnel", int(t[0]), (9.0, 9.0), k))
    live.on_event(Event(0, EventKind.TRANSITION, "SPIN_UP", -1, "PREFLIGHT -> SPIN_UP", {"from": "PREFLIGHT", "to": "SPIN_UP"}))
    live.on_event(Event(10, EventKind.INTERLOCK, "SAFE", 3, "interlock 'damping' tripped", {}, EventLevel.ERROR))
    live.set_prediction(prediction())
    for i, v in enumerate((8.0, 9.0, 10.0)):
        live.add_assessment(Assessment(i + 1, i, v, 2000.0, 0, 1,
                                       (ModeEstimate("backward", 1.8 + 0.06 * (v - 8), 0.012 * (11.4 - v) / 4.4, 0.01, 0.001),
                                        ModeEstimate("forward", 3.6, 0.02, 0.01, 0.002)), 11.3, (11.0, 11.6)))
    # an interval with an unbounded end (too few steps), and a ground-test step (tunnel off): neither breaks the view,
    # and the ground step is no point of the damping-against-speed chart
    live.add_assessment(Assessment(4, 3, 10.5, 2000.0, 0, 1, (ModeEstimate("backward", 1.9, 0.004, 0.01, 0.002),),
                                   11.2, (10.8, None)))
    live.add_assessment(Assessment(5, 4, 0.1, 0.0, 0, 1, (ModeEstimate("backward", 2.3, 0.02, 0.01, 0.002),),
                                   phase="ground"))
    assert live.v_crit_extrapolated == (11.2, (10.8, None))
    # no crossing in range: the extrapolated line moves to the interval's lower end (an earlier crossing would stand)
    live.add_assessment(Assessment(6, 5, 11.0, 2000.0, 0, 1, (ModeEstimate("backward", 1.9, 0.015, 0.01, 0.002),),
                                   None, (14.97, None)))
    assert live.v_crit_extrapolated == (None, (14.97, None))
    live.close()
    live.close()                                              # safe twice
    assert live.failed is None and live.link.dropped == 0
    assert bus.stats().consumers["live"]["errors"] == 0
    assert path.read_bytes()[:4] == b"RRF2"
    assert live.samples == 100 * 40 + 200 and live.points["backward"][-1][0] == 11.0
    # batched: one set of columns per 0.5 s of data per entity, not one per driver batch
    assert live.batches <= 4 * 4 + 4
    ver = _rerun("rrd", "verify", str(path))
    assert ver.returncode == 0, ver.stderr
    out = _rerun("rrd", "print", str(path)).stdout
    # values sharing a unit are one multi-series entity (was one entity per value, and accel_raw)
    for entity in ("/timeseries/accel/rad_s2", "/timeseries/accel/m_s2", "/timeseries/tach/rpm", "/timeseries/tunnel/m_s",
                   "/procedure/state", "/procedure/log", "/campaign/damping/measured/backward",
                   "/campaign/damping/predicted/backward", "/campaign/frequency/v_crit_extrapolated",
                   "/campaign/damping/v_crit_predicted"):
        assert entity in out, f"{entity} missing from the stream"
    assert "Blueprint" in out
    # read back with rerun-sdk alone (its chunk reader): every sample, at its time
    series = read_rrd_series(path)
    t, v = series["/timeseries/accel/rad_s2"]
    t_ref = np.arange(4000) * 500_000
    assert v.shape == (4000, 2) and np.allclose(t, t_ref / 1e9)
    assert np.allclose(v[:, 0], np.sin(t_ref / 1e8)) and np.allclose(v[:, 1], np.cos(t_ref / 1e8))
    assert series["/timeseries/tunnel/m_s"][1].shape == (100, 2)
    # by default only what the blueprint shows is streamed: the raw sensor axes (m/s2) stay in the recording
    lean = LiveView.to_rrd(tmp_path / "lean.rrd")
    lean(SampleBatch("accel", np.arange(3), np.ones((3, 3)), np.arange(3), names))
    lean.close()
    assert set(read_rrd_series(tmp_path / "lean.rrd")) == {"/timeseries/accel/rad_s2"}


def test_series_entities_group_values_by_unit():
    assert series_entity("accel", "pitch_acc_rad_s2") == series_entity("accel", "yaw_acc_rad_s2") == "timeseries/accel/rad_s2"
    assert series_entity("accel", "node2_y_m_s2") == "timeseries/accel/m_s2"
    assert series_entity("tach.rpm", "rotor_speed_rpm") == "timeseries/tach/rpm"
    assert series_entity("pwm.command", "target_rpm") == "timeseries/pwm/command/rpm"
    assert series_entity("pwm.status", "enabled") == "timeseries/pwm/status/value"


def test_blueprint_and_ticks():
    bp = blueprint()
    assert bp is not None
    assert _ticks(6.0, 14.0) == [6.0, 7.0, 8.0, 9.0, 10.0, 11.0, 12.0, 13.0, 14.0] or _ticks(6.0, 14.0)[0] == 6.0
    assert _ticks(-1.0, 4.0)[0] == -1.0 and _ticks(1.0, 1.0) == [1.0]


# ---------------------------------------------------------------------------- the link's watchdog

class StuckStream:
    """A rerun stream whose calls never return (a viewer that accepts and never reads), or fail."""

    def __init__(self, flush_fails=False):
        self.entered = threading.Event()
        self.release = threading.Event()
        self.flush_fails = flush_fails
        self.flushes = 0
        self.flushed = threading.Semaphore(0)

    def send_blueprint(self, bp):
        pass

    def block(self, rec):
        self.entered.set()
        self.release.wait()

    def flush(self, timeout_sec):
        self.flushes += 1
        self.flushed.release()
        if self.flush_fails:
            raise RuntimeError("Flush timed out - not all log messages were sent")

    def disconnect(self):
        self.block(self)


class DeadViewer:
    def __init__(self):
        self.code = None

    def exit_code(self):
        return self.code


def _link(rec, wall, **kw):
    told = []
    link = RerunLink(rec, notify=told.append, wall=wall, stall_s=2.0, close_timeout_s=0.5, **kw)
    return link, told


def test_a_viewer_that_never_answers_is_dropped_and_reported_once():
    wall = SimClock()
    rec = StuckStream()
    link, told = _link(rec, wall)
    assert link.submit(rec.block)
    assert rec.entered.wait(10)                          # the worker is stuck inside rerun now
    assert link.check()                                  # not yet: 0 s of the 2 s
    wall.advance(2.0)
    assert not link.check() and not link.submit(lambda r: None)
    assert len(told) == 1 and "has not answered for 2 s" in told[0] and "goes on" in told[0]
    t0 = time.monotonic()
    link.close()                                         # never waits for a stuck viewer
    assert time.monotonic() - t0 < 0.5 and len(told) == 1
    assert link.holds_exit                               # `whirl` then ends without the interpreter's teardown
    rec.release.set()


def test_a_dead_viewer_process_flush_timeouts_and_a_full_queue_fail_the_link():
    wall = SimClock()
    viewer = DeadViewer()
    link, told = _link(StuckStream(), wall, viewer=viewer)
    assert link.submit(lambda r: None)
    assert not link.holds_exit                           # a working link never holds the exit
    viewer.code = 1
    assert not link.submit(lambda r: None) and "exited (code 1)" in told[0]
    assert not link.holds_exit                           # nor one whose viewer has exited
    # flushes that time out (the stream is not taken)
    rec = StuckStream(flush_fails=True)
    link, told = _link(rec, wall, flush_every_s=0.5, max_flush_failures=2)
    for _ in range(2):
        wall.advance(1.0)                                # a flush is due after the next task
        assert link.submit(lambda r: None)
        assert rec.flushed.acquire(timeout=10)
    assert not link.check() and "flushes in a row" in told[0]
    # a queue that stays full
    rec = StuckStream()
    link, told = _link(rec, wall, queue_tasks=2)
    link.submit(rec.block)
    assert rec.entered.wait(10)
    link.submit(lambda r: None)
    link.submit(lambda r: None)
    assert not link.submit(lambda r: None) and link.dropped == 1
    wall.advance(2.0)
    assert not link.check() and told
    rec.release.set()


def test_batches_dropped_behind_a_slow_viewer_are_reported_at_close():
    rec = StuckStream()
    link, told = _link(rec, SimClock(), queue_tasks=1)
    link.submit(rec.block)
    assert rec.entered.wait(10)
    link.submit(lambda r: None)                          # fills the queue
    assert not link.submit(lambda r: None) and link.dropped == 1
    rec.release.set()                                    # the viewer catches up before the stall limit
    link.close()
    assert link.failed is None and told == ["live view: 1 batches dropped (the viewer fell behind); the "
                                            "recording has every sample"]


# ---------------------------------------------------------------------------- whirl run --viewer, for real

DEAD = "import sys\nsys.exit(1)\n"          # like rerun without a display: it dies at once
SILENT = """import socket, sys, os, time
port = int(sys.argv[sys.argv.index("--port") + 1])
open(os.environ["FAKE_VIEWER_PID"], "w").write(str(os.getpid()))
s = socket.socket(); s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
s.bind((sys.argv[sys.argv.index("--bind") + 1], port)); s.listen(8)
held = []
while True:                                 # accept every connection and never read or answer
    c, _ = s.accept(); held.append(c)
"""
# a short run that trips soon after 12 m/s; no ground test (the scenario this was written for, before the default
# campaign began with one: the viewer's failure, not the model update, is under test); rigid blades for the
# prediction and the twin (the viewer's failure, not the model, is under test: 3 s of CPU less in each of the three
# processes; the rigid-blade V_crit, 11.9 m/s, is below 12 m/s too); 10 s windows: the damping interlock trips on the
# first window at 12 m/s (51 s of simulated time instead of 81 s with two 20 s windows, 40 % less CPU per process)
RUN = ["demonstrator", "--rig", "flexible_pylon", "--backend", "sim", "--fast", "--seed", "3", "--status-every", "0",
       "--set", "plan.ground_test.enabled=false", "--set", "plan.tunnel.steps.range.start_m_s=12.0", "--set", "plan.acquisition.dwell_s=10",
       "--set", "plan.safety.tick_s=0.05", "--set", "plan.tunnel.settle_time_s=3",
       *[x for k in ("in_plane_h", "traction_w", "out_of_plane_v", "torsion_t")
         for x in ("--set", f"model.shape_functions.{k}=0")], "--json"]


def _start(tmp_path, name, viewer_script=None, port=None):
    """``whirl run`` in its own process (with ``--viewer`` when a fake viewer program is given)."""
    env = dict(os.environ, RERUN_ANALYTICS="false", FAKE_VIEWER_PID=str(tmp_path / f"{name}.pid"))
    argv = [sys.executable, "-c", "import sys; from whirlrig.rig.cli import main; sys.exit(main())", "run", *RUN,
            "--record", str(tmp_path / f"{name}.mcap")]
    if viewer_script is not None:
        exe = tmp_path / f"{name}_viewer"
        exe.write_text(f"#!{sys.executable}\n{viewer_script}")
        exe.chmod(0o755)
        env["WHIRL_VIEWER"] = str(exe)
        argv += ["--viewer", "--viewer-port", str(port)]
    return subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=tmp_path)


def _finish(tmp_path, name, proc, t0):
    try:
        out, err = proc.communicate(timeout=120)       # the process exits by itself (~15 s), or this fails
    finally:
        pid = tmp_path / f"{name}.pid"
        if pid.exists():                               # the silent fake viewer stays up like a real one: stop it
            os.kill(int(pid.read_text()), 9)
    wall = time.monotonic() - t0
    rd = RecordingReader(tmp_path / f"{name}.mcap")
    states = [(t, json.loads(d)["state"]) for _, t, d in rd.raw_messages(["/procedure/state"])]
    safe_s = next(t for t, s in states if s == "SAFE") / 1e9
    return {"rc": proc.returncode, "out": out + err, "summary": json.loads(out.strip().splitlines()[-1]),
            "safe_s": safe_s, "wall_s": wall}


def test_whirl_run_with_a_viewer_that_dies_or_never_answers_ends_safe_and_exits(tmp_path):
    """Three runs side by side: no viewer (the reference), a viewer that dies at once, one that
    accepts the connection and never answers."""
    t0 = time.monotonic()
    procs = {"ref": _start(tmp_path, "ref"), "dead": _start(tmp_path, "dead", DEAD, 19970),
             "silent": _start(tmp_path, "silent", SILENT, 19971)}
    res = {k: _finish(tmp_path, k, p, t0) for k, p in procs.items()}
    ref = res["ref"]
    assert ref["rc"] == 3 and ref["summary"]["final_state"] == "SAFE", ref["out"][-2000:]
    assert "live view" not in ref["out"]
    for kind in ("dead", "silent"):
        r = res[kind]
        assert r["rc"] == ref["rc"] and r["summary"]["final_state"] == "SAFE", r["out"][-2000:]
        assert abs(r["safe_s"] - ref["safe_s"]) <= 2.0, kind       # SAFE not delayed (simulated time)
        assert r["out"].count("live view stopped") == 1, r["out"][-2000:]   # one WARNING event, then without it
        assert r["wall_s"] < 1.5 * ref["wall_s"] + 15.0, kind      # and the process exits (bounded teardown)
    assert "exited (code 1)" in res["dead"]["out"]
