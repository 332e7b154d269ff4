"""Benchmark of the rerun live view against the MCAP recording of the same run.

Run: ``python benchmarks/live_view.py [--plan full|short] [--repeat 2]``; prints one JSON object.

The README's main job (``whirl run demonstrator --rig flexible_pylon --backend sim --fast``, the
whole rehearsal) runs in this process with ``--record`` only (the baseline) and with ``--record``
and ``--rrd`` (the live-view stream saved headless), alternately, ``repeat`` times each, so that the
load of the machine falls on both alike. Figures:

* ``rrd_over_mcap`` = size of the ``.rrd`` / size of the MCAP of the same run (target <= 2);
* ``slowdown`` = median wall time with ``--rrd`` / median wall time without (target <= 1.2), and
  ``cpu_time_ratio``, the same for the CPU time of the process (all threads), which the rest of the
  machine's load disturbs less;
* ``rrd_chunks``: rerun chunks in the file (the unbatched stream had 222,971), and the figures of the
  runs themselves (simulated seconds, speed-up over real time);
* ``replay``: the baseline recording's samples fed again, as the bus delivered them, through a
  :class:`~whirlrig.rig.live.LiveView` to an ``.rrd``: the live view's own CPU time (all threads)
  over the whole run's, a figure that another job's load on the machine hardly moves.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import resource
import statistics
import sys
import tempfile
from pathlib import Path

from whirlrig.base.clock import MonotonicClock
from whirlrig.rig.cli import main as whirl

WALL = MonotonicClock()
MAIN_JOB = ["run", "demonstrator", "--rig", "flexible_pylon", "--backend", "sim", "--fast", "--status-every", "0",
            "--json"]
SHORT = ["--set", "plan.tunnel.steps.range.start_m_s=11.0", "--set", "plan.acquisition.dwell_s=20",
         "--set", "plan.safety.tick_s=0.05", "--set", "plan.tunnel.settle_time_s=3"]


def one_run(folder: Path, name: str, rrd: bool, extra: list) -> dict:
    mcap = folder / f"{name}.mcap"
    argv = MAIN_JOB + ["--record", str(mcap)] + extra
    if rrd:
        argv += ["--rrd", str(folder / f"{name}.rrd")]
    else:
        argv += ["--no-viewer"]
    out = io.StringIO()
    t0 = WALL.now_ns()
    cpu0 = _cpu_s()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
        rc = whirl(argv)
    wall = (WALL.now_ns() - t0) / 1e9
    cpu = _cpu_s() - cpu0
    summary = json.loads(out.getvalue().strip().splitlines()[-1])
    res = {"rc": rc, "wall_s": round(wall, 2), "cpu_s": round(cpu, 2), "simulated_s": round(summary["duration_s"], 1),
           "speedup": round(summary["duration_s"] / wall, 1), "mcap_MB": round(mcap.stat().st_size / 1e6, 2)}
    if rrd:
        res["rrd_MB"] = round((folder / f"{name}.rrd").stat().st_size / 1e6, 2)
        res["rrd_chunks"] = count_chunks(folder / f"{name}.rrd")
    return res


def _cpu_s() -> float:
    """CPU time of this process, every thread (rerun's encoder threads too) [s]: less sensitive than
    wall time to what else the machine runs."""
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def count_chunks(path: Path) -> int:
    from rerun.chunk import RrdReader

    return sum(1 for _ in RrdReader(str(path)).stream())


def replay(mcap: Path, rrd: Path) -> dict:
    """The live view's CPU time for the samples of a recorded run (batches and samples in time order)."""
    import numpy as np

    from whirlrig.base.samples import Sample, SampleBatch
    from whirlrig.rig.live import LiveView
    from whirlrig.rig.recording import RecordingReader

    rd = RecordingReader(mcap)
    items, fields = [], {}
    for topic in rd.topics():
        kind = rd.topic_kind(topic)
        if kind not in ("batch", "sample"):
            continue
        ch, names = topic.strip("/").replace("/", "."), rd.channel_fields(topic)
        t, c = rd.batch(topic)
        if kind == "batch":
            per = 10 if ch == "accel" else 1                      # the simulated drivers' batch sizes
            for k in range(0, t.size, per):
                sl = slice(k, k + per)
                items.append((int(t[k]), SampleBatch(ch, t[sl], np.column_stack([c[n][sl] for n in names]),
                                                      c["seq"][sl], names)))
        else:
            fields[ch] = names
            cols = [c[n] for n in names]
            items += [(int(t[i]), Sample(ch, int(t[i]), tuple(float(x[i]) for x in cols), i)) for i in range(t.size)]
    items.sort(key=lambda it: it[0])
    cpu0 = _cpu_s()
    live = LiveView.to_rrd(rrd, fields=lambda ch, n: fields.get(ch, tuple(f"value_{i}" for i in range(n))))
    for _, it in items:
        live(it)
    live.close()
    return {"items": len(items), "cpu_s": round(_cpu_s() - cpu0, 2), "failed": live.failed,
            "dropped": live.link.dropped}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plan", choices=("full", "short"), default="full",
                    help="full: the README's main job (default); short: from 11 m/s with 20 s windows")
    ap.add_argument("--repeat", type=int, default=2, help="runs of each kind, alternating (default 2)")
    args = ap.parse_args(argv)
    extra = [] if args.plan == "full" else SHORT
    runs = {"without_rrd": [], "with_rrd": []}
    load0 = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as d:
        folder = Path(d)
        for i in range(args.repeat):
            runs["without_rrd"].append(one_run(folder, f"base{i}", False, extra))
            runs["with_rrd"].append(one_run(folder, f"rrd{i}", True, extra))
        rep = replay(folder / "base0.mcap", folder / "replay.rrd")
    base = statistics.median(r["wall_s"] for r in runs["without_rrd"])
    live = statistics.median(r["wall_s"] for r in runs["with_rrd"])
    cpu_ratio = statistics.median(r["cpu_s"] for r in runs["with_rrd"]) / statistics.median(
        r["cpu_s"] for r in runs["without_rrd"])
    ratio = [r["rrd_MB"] / r["mcap_MB"] for r in runs["with_rrd"]]
    out = {"benchmark": "live_view", "plan": args.plan, "python": sys.version.split()[0], "cpus": os.cpu_count(),
           "load_avg_1min_start_end": [round(load0, 2), round(os.getloadavg()[0], 2)], "runs": runs,
           "median_wall_without_rrd_s": base, "median_wall_with_rrd_s": live,
           "slowdown": round(live / base, 3), "cpu_time_ratio": round(cpu_ratio, 3), "slowdown_target": 1.2,
           "rrd_over_mcap": round(max(ratio), 3), "rrd_over_mcap_target": 2.0,
           "replay": rep | {"live_view_cpu_over_run_cpu": round(
               rep["cpu_s"] / statistics.median(r["cpu_s"] for r in runs["without_rrd"]), 3)}}
    print(json.dumps(out, indent=1))
    return 0 if out["slowdown"] <= 1.2 and out["rrd_over_mcap"] <= 2.0 else 1


if __name__ == "__main__":
    sys.exit(main())
