"""Benchmark of the acquisition and recording path, and of the simulated campaign speed.

Run: ``python benchmarks/acquisition.py [--seconds 120] [--channels 8] [--no-campaign]``; prints one JSON object.

1. **Acquisition** (the path every sample takes in a run): ``channels`` accelerometer
   values at 2 kHz in 20 ms batches (pitch, yaw and raw sensor axes), the tachometer's
   rpm (100 Hz), the tunnel (20 Hz), the PWM status (10 Hz) and duty commands (50 Hz),
   published on one :class:`~whirlrig.base.bus.AcquisitionBus` to the MCAP
   :class:`~whirlrig.rig.recording.Recorder` (zstd, a chunk per second of data; once with the
   per-sample Plot channels, the default, and once with the batched channels only), the
   :class:`~whirlrig.base.bus.WindowBuffer` and the
   :class:`~whirlrig.base.bus.SignalMonitor`. The samples are generated
   beforehand, so only the path is timed. Then the file is read back and every
   accelerometer sample counted: ``lost`` must be 0.
   Baseline, measured in the same run: the raw ``mcap`` writer writing the same message
   bytes (already encoded) with the same chunking: ``ratio`` = our time / baseline time.
2. **Simulated campaign speed**: the default plan on the digital twin
   (``whirl run demonstrator --fast`` without the CLI), simulated seconds per wall second,
   with and without the one-off prediction, and the trip-to-motor-command time.
3. **Safety-loop load** (``--load-factor 5``, real time): a 20 ms tick loop paced on the wall
   clock publishes ``load_factor`` x the nominal rate of (1) into the recorder, the window
   buffer and the signal monitor, and counts the ticks whose own work took longer than the
   tick (an overrun; ``late_ticks`` also counts those finished after the next deadline for
   any reason, the OS not running the process on a busy machine included). Baseline in the same run: the recorder as a synchronous consumer
   with its chunk flush in the loop (how the runner did it before issue 9); against it the
   recorder behind the bus's ThreadedSink (how the runner does it now).
4. **A blocked PWM request** (real time): the wire-level PWM emulator stops answering; the
   longest wall time of one ``pwm.poll()`` with the runner's asynchronous retries (a wait
   budget of 0.55 tick) against the synchronous driver (4 attempts of 50 ms), same run.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

from whirlrig.base.bus import AcquisitionBus, RecorderSink, SignalMonitor, ThreadedSink, WindowBuffer
from whirlrig.base.clock import MonotonicClock
from whirlrig.rig.recording import Recorder, RecordingReader
from whirlrig.base.samples import Sample, SampleBatch

WALL = MonotonicClock()


def make_items(seconds: float, n_channels: int, seed: int = 0) -> list:
    rng = np.random.default_rng(seed)
    names = ("pitch_acc_rad_s2", "yaw_acc_rad_s2") + tuple(f"node{1 + i // 3}_{'xyz'[i % 3]}_m_s2"
                                                             for i in range(max(n_channels - 2, 0)))
    items = []
    n_batches = int(round(seconds / 0.02))
    for k in range(n_batches):
        idx = np.arange(40 * k, 40 * k + 40)
        t = (idx * 500_000).astype(np.int64)
        items.append(SampleBatch("accel", t, rng.normal(size=(40, len(names))), idx, names))
        t0 = int(t[0])
        items.append(SampleBatch("tach.rpm", np.array([t0, t0 + 10_000_000]), 2000 + rng.normal(size=(2, 1)),
                                 np.array([2 * k, 2 * k + 1]), ("rotor_speed_rpm",)))
        items.append(Sample("pwm.command", t0, (41.0, 2000.0, 1.0), k))
        if k % 5 == 0:
            items.append(Sample("pwm.status", t0, (41.0, 1.0, 24.0, 1.2, 41.0), k // 5))
        if k % 2 == 0:
            items.append(Sample("tunnel", t0, (9.0 + 0.01 * rng.normal(), 9.0, 49.6, 1.225), k // 2))
    return items


def describe(bus: AcquisitionBus) -> None:
    bus.describe("accel", contiguous=True)
    bus.describe("pwm.command", ("duty_percent", "target_rpm", "loop_engaged"))
    bus.describe("pwm.status", ("duty_percent", "enabled", "supply_V", "current_A", "commanded_percent"))
    bus.describe("tunnel", ("speed_m_s", "setpoint_m_s", "dp_Pa", "density_kg_m3"))


def bench_acquisition(seconds: float, n_channels: int, folder: Path) -> dict:
    items = make_items(seconds, n_channels)
    n_samples = sum(len(i) if isinstance(i, SampleBatch) else 1 for i in items)
    n_accel = sum(len(i) for i in items if i.channel == "accel")

    # -- the real path: bus -> recorder + window buffer + monitor; without and with the Plot channels
    def real_path(path: Path, plot: bool):
        bus = AcquisitionBus()
        describe(bus)
        rec = Recorder(path, fields=bus.fields, plot_channels=plot)
        bus.subscribe(rec, name="recorder")
        bus.subscribe(WindowBuffer(60.0), name="windows")
        bus.subscribe(SignalMonitor(1.0, (0.5, 8.0)), name="monitor")
        t0 = WALL.now_ns()
        for it in items:
            bus.publish(it)
            if it.channel == "accel":
                rec.tick(int(it.t_ns[-1]))
        rec.close()
        return (WALL.now_ns() - t0) / 1e9, bus, rec.messages

    flat_s, _, flat_messages = real_path(folder / "batched_only.mcap", plot=False)
    path = folder / "bench.mcap"
    ours_s, bus, messages = real_path(path, plot=True)
    size = path.stat().st_size
    flat_size = (folder / "batched_only.mcap").stat().st_size

    # -- read back: lost = samples published - samples in the file (and counter gaps)
    rd = RecordingReader(path)
    t, cols = rd.batch("/accel")
    gaps = int(np.sum(np.maximum(np.diff(cols["seq"]) - 1, 0))) if t.size else 0
    lost = (n_accel - t.size) + gaps + bus.lost()

    # -- baseline: the raw mcap writer, same message bytes (pre-encoded), same chunking
    from mcap.writer import CompressionType, Writer

    encoded = []
    topics = {}
    for it in items:
        if isinstance(it, SampleBatch):
            msg = {"t_ns": it.t_ns.tolist(), "seq": it.seq.tolist()}
            for j, n in enumerate(it.names):
                msg[n] = it.values[:, j].tolist()
            log = int(it.t_ns[0])
        else:
            msg = {"t_ns": it.t_ns, "seq": it.seq, **dict(zip(bus.fields(it.channel, len(it.values)), it.values))}
            log = it.t_ns
        topics.setdefault(it.channel, len(topics) + 1)
        encoded.append((topics[it.channel], log, json.dumps(msg, separators=(",", ":")).encode()))
    # a second baseline: the JSON encoding alone (what the recorder adds to the raw write)
    t0 = WALL.now_ns()
    for it in items:
        if isinstance(it, SampleBatch):
            msg = {"t_ns": it.t_ns.tolist(), "seq": it.seq.tolist()}
            for j, n in enumerate(it.names):
                msg[n] = it.values[:, j].tolist()
            json.dumps(msg, separators=(",", ":")).encode()
    encode_s = (WALL.now_ns() - t0) / 1e9
    bpath = folder / "baseline.mcap"
    t0 = WALL.now_ns()
    with open(bpath, "wb") as f:
        w = Writer(f, chunk_size=4 * 1024 * 1024, compression=CompressionType.ZSTD)
        w.start()
        for name, cid in topics.items():
            sid = w.register_schema(name, "jsonschema", b'{"type":"object"}')
            w.register_channel("/" + name, "json", sid)
        chunk_t0 = None
        for cid, log, data in encoded:
            w.add_message(cid, log, data, log)
            if chunk_t0 is None:
                chunk_t0 = log
            elif log - chunk_t0 >= 1_000_000_000:
                w.flush()
                chunk_t0 = None
        w.finish()
    base_s = (WALL.now_ns() - t0) / 1e9
    return {
        "data_seconds": seconds, "accel_channels": n_channels, "accel_rate_hz": 2000,
        "samples": n_samples, "accel_samples": n_accel, "messages": len(items),
        "wall_s": round(ours_s, 3), "samples_per_s": round(n_samples / ours_s),
        "accel_values_per_s": round(n_accel * n_channels / ours_s),
        "realtime_factor": round(seconds / ours_s, 1), "lost": int(lost), "file_MB": round(size / 1e6, 2),
        "mcap_messages": messages, "file_MB_per_hour": round(size / 1e6 * 3600 / seconds),
        "without_plot_channels": {"wall_s": round(flat_s, 3), "file_MB": round(flat_size / 1e6, 2),
                                  "mcap_messages": flat_messages},
        "plot_channels_size_ratio": round(size / flat_size, 2), "plot_channels_time_ratio": round(ours_s / flat_s, 2),
        "baseline_raw_mcap_same_bytes_s": round(base_s, 3), "ratio_to_baseline": round(ours_s / base_s, 2),
        "json_encoding_of_the_batches_s": round(encode_s, 3),
        "ratio_to_encode_plus_raw_write": round(ours_s / (base_s + encode_s), 2),
        "chunks": rd.report.chunks,
    }


def bench_campaign(folder: Path) -> dict:
    from whirlrig.drivers.rigset import open_rig_devices
    from whirlrig.procedures.assess import Assessor, predict_summary
    from whirlrig.procedures.machine import ProcedureMachine
    from whirlrig.procedures.operator import ScriptedOperator
    from whirlrig.procedures.plan import load_plan
    from whirlrig.procedures.runner import Runner
    from whirlrig.rig.session import with_sim_devices
    from whirlrig.rig.wiring import speed_loop_for
    from whirlrig.base.config import load_rig

    rig = with_sim_devices(load_rig("flexible_pylon"))
    plan = load_plan("demonstrator", rig=rig)
    devs = open_rig_devices(rig, "sim", seed=1)
    pred_s = []

    def predictor(cmd):
        t0 = WALL.now_ns()
        try:
            return predict_summary(rig, cmd)
        finally:
            pred_s.append((WALL.now_ns() - t0) / 1e9)

    rec = Recorder(folder / "campaign.mcap")
    runner = Runner(ProcedureMachine(plan), devs, clock=devs.clock, speed_loop=speed_loop_for(devs), recorder=rec,
                    assessor=Assessor(plan, rotation=rig.operating.rotation, air_density_kg_m3=rig.air.density_kg_m3),
                    predictor=predictor,
                    operator=ScriptedOperator(devs.clock, auto_ack_s=3.0))
    try:
        res = runner.run()
    finally:
        devs.close()
    loop_wall = res.wall_s - sum(pred_s)
    return {
        "plan": plan.name, "outcome": res.outcome, "trip": None if res.trip is None else res.trip.interlock,
        "reason": res.reason, "steps_assessed": len(res.assessments),
        "last_v_m_s": None if not res.assessments else round(res.assessments[-1].v_m_s, 2),
        "simulated_s": round(res.duration_s, 1), "wall_s": round(res.wall_s, 1),
        "sim_s_per_wall_s": round(res.duration_s / res.wall_s, 1),
        "prediction_wall_s": round(sum(pred_s), 1),
        "sim_s_per_wall_s_without_prediction": round(res.duration_s / loop_wall, 1),
        "ticks": res.ticks, "tick_s": plan.tick_s,
        "wall_per_tick_ms": round(1000 * loop_wall / max(res.ticks, 1), 2),
        "trip_to_motor_command_sim_s": res.trip_to_motor_s,
        "trip_to_motor_command_wall_ms": None if res.trip_to_motor_wall_s is None
        else round(1000 * res.trip_to_motor_wall_s, 3),
        "samples": res.bus.total_published, "lost": res.bus.total_lost,
    }


def _tick_items(k: int, rate_hz: float, n_channels: int, rng) -> list:
    """One 20 ms tick of data at ``rate_hz`` accelerometer rows (plus the slow streams)."""
    per = int(round(rate_hz * 0.02))
    names = ("pitch_acc_rad_s2", "yaw_acc_rad_s2") + tuple(f"node{1 + i // 3}_{'xyz'[i % 3]}_m_s2"
                                                             for i in range(max(n_channels - 2, 0)))
    idx = np.arange(per * k, per * (k + 1))
    t = (idx * (1e9 / rate_hz)).astype(np.int64)
    t0 = int(t[0])
    out = [SampleBatch("accel", t, rng.normal(size=(per, len(names))), idx, names),
           SampleBatch("tach.rpm", np.array([t0, t0 + 10_000_000]), 2000 + rng.normal(size=(2, 1)),
                       np.array([2 * k, 2 * k + 1]), ("rotor_speed_rpm",)),
           Sample("pwm.command", t0, (41.0, 1.0, 41.0), k)]
    if k % 5 == 0:
        out.append(Sample("pwm.status", t0, (41.0, 1.0, 24.0, 1.2, 41.0), k // 5))
    if k % 2 == 0:
        out.append(Sample("tunnel", t0, (9.0, 9.0, 49.6, 1.225), k // 2))
    return out


def _loop(seconds: float, rate_hz: float, n_channels: int, path: Path, threaded: bool) -> dict:
    """The safety loop's share of the acquisition at a 20 ms tick on the wall clock."""
    rng = np.random.default_rng(1)
    ticks = int(round(seconds / 0.02))
    items = [_tick_items(k, rate_hz, n_channels, rng) for k in range(ticks)]       # generated beforehand
    bus = AcquisitionBus()
    describe(bus)
    rec = Recorder(path, fields=bus.fields)
    sink = None
    if threaded:
        sink = ThreadedSink(RecorderSink(rec), name="recorder")
        bus.subscribe(sink, name="recorder")
    else:
        bus.subscribe(rec, name="recorder")
    bus.subscribe(WindowBuffer(60.0), name="windows")
    bus.subscribe(SignalMonitor(1.0, (0.5, 8.0)), name="monitor")
    tick_ns = 20_000_000
    work, late = [], 0
    deadline = WALL.now_ns()
    for k in range(ticks):
        start = WALL.now_ns()
        for it in items[k]:
            bus.publish(it)
        if not threaded:
            rec.tick(int(items[k][0].t_ns[-1]))              # the old runner's chunk flush, in the loop
        end = WALL.now_ns()
        work.append((end - start) / 1e6)
        if end > deadline + tick_ns:                          # finished after the next deadline, any cause
            late += 1                                         # (also the OS not running us on a busy machine)
        deadline += tick_ns
        if deadline > WALL.now_ns():
            WALL.sleep((deadline - WALL.now_ns()) / 1e9)
        else:
            deadline = WALL.now_ns()
    if sink is not None:
        sink.close()
    else:
        rec.close()
    w = np.asarray(work)
    t, _ = RecordingReader(path).batch("/accel")
    over = int(np.sum(w > tick_ns / 1e6))                    # the tick's own work longer than the tick
    return {"ticks": ticks, "overruns": over, "overrun_fraction": round(over / ticks, 4), "late_ticks": late,
            "tick_work_ms_max": round(float(w.max()), 2), "tick_work_ms_p99": round(float(np.percentile(w, 99)), 3),
            "tick_work_ms_median": round(float(np.median(w)), 3), "accel_rows_recorded": int(t.size),
            "dropped": 0 if sink is None else sink.dropped,
            "queue_high_water": None if sink is None else sink.high_water}


def bench_load(seconds: float, factor: float, n_channels: int, folder: Path) -> dict:
    rate = 2000.0 * factor
    base = _loop(seconds, rate, n_channels, folder / "sync.mcap", threaded=False)
    ours = _loop(seconds, rate, n_channels, folder / "threaded.mcap", threaded=True)
    return {"load_factor": factor, "accel_rate_hz": rate, "accel_channels": n_channels, "tick_s": 0.02,
            "seconds_each": seconds, "baseline_flush_in_the_loop": base, "threaded_sink": ours,
            "overruns_ratio_to_baseline": round(ours["overruns"] / max(base["overruns"], 1), 3),
            "max_tick_work_ratio_to_baseline": round(ours["tick_work_ms_max"] / base["tick_work_ms_max"], 3)}


def bench_blocked_pwm() -> dict:
    """Longest pwm.poll() [ms] against a PWM controller that stopped answering."""
    from whirlrig.base.config import load_rig
    from whirlrig.base.errors import DeviceTimeout
    from whirlrig.drivers.rigset import open_rig_devices
    from whirlrig.rig.session import with_sim_devices

    out = {}
    for mode in ("synchronous", "asynchronous"):
        devs = open_rig_devices(with_sim_devices(load_rig("flexible_pylon")), "wire", seed=1)
        try:
            pwm = devs.pwm
            devs.wire.pwm.faults.silent = True
            if mode == "asynchronous":
                pwm.asynchronous, pwm.request_budget_s, pwm.budget_period_s = True, 0.55 * 0.02, 0.02
            worst, raised_after = 0.0, None
            for k in range(30):
                devs.clock.sleep(0.2)                          # a heartbeat due at every poll
                t0 = WALL.now_ns()
                try:
                    pwm.poll()
                except DeviceTimeout:
                    raised_after = raised_after or k + 1
                worst = max(worst, (WALL.now_ns() - t0) / 1e6)
                if mode == "synchronous" and raised_after:
                    break
            out[mode] = {"worst_poll_ms": round(worst, 1), "raised_after_polls": raised_after}
        finally:
            devs.wire.pwm.faults.silent = False
            devs.close()
    out["tick_ms"] = 20.0
    out["ratio_async_to_sync"] = round(out["asynchronous"]["worst_poll_ms"] / out["synchronous"]["worst_poll_ms"], 3)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=120.0, help="seconds of data through the acquisition path")
    ap.add_argument("--channels", type=int, default=8, help="accelerometer values per sample (pitch, yaw + raw axes)")
    ap.add_argument("--no-campaign", action="store_true", help="skip the simulated campaign")
    ap.add_argument("--load-factor", type=float, default=5.0, help="safety-loop load: x the nominal rate (0: skip)")
    ap.add_argument("--load-seconds", type=float, default=20.0, help="wall seconds of each load run")
    args = ap.parse_args(argv)
    out = {"benchmark": "acquisition", "python": sys.version.split()[0], "cpus": os.cpu_count()}
    with tempfile.TemporaryDirectory() as d:
        folder = Path(d)
        out["acquisition"] = bench_acquisition(args.seconds, args.channels, folder)
        if not args.no_campaign:
            out["campaign"] = bench_campaign(folder)
        if args.load_factor > 0:
            out["safety_loop_load"] = bench_load(args.load_seconds, args.load_factor, args.channels, folder)
            out["blocked_pwm_request"] = bench_blocked_pwm()
    print(json.dumps(out, indent=1))
    ok = out["acquisition"]["lost"] == 0
    if "safety_loop_load" in out:
        ok = ok and out["safety_loop_load"]["threaded_sink"]["overruns"] == 0
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
