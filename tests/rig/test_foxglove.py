"""Recordings Foxglove opens natively: the standard ``mcap`` reader opens a ``whirl run`` recording, its
Log channel is the well-known ``foxglove.Log`` schema, its Plot channels have one valid message per
sample at the sample's Unix-epoch time, and ``docs/foxglove_layout.json`` names only what is recorded."""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import numpy as np
import pytest

from whirlrig.base.clock import SIM_EPOCH_NS, MonotonicClock
from whirlrig.base.samples import SampleBatch
from whirlrig.procedures.events import Event, EventKind, EventLevel
from whirlrig.rig.cli import main as whirl
from whirlrig.rig.recording import LOG_TOPIC, Recorder, RecordingReader

REPO = Path(__file__).resolve().parents[2]
WELL_KNOWN_LOG = json.loads((REPO / "tests" / "data" / "foxglove" / "Log.json").read_text(encoding="utf-8"))
LAYOUT = REPO / "docs" / "foxglove_layout.json"



def _strict_json(data: bytes):
    """JSON as a standard parser reads it: NaN and Infinity are not numbers there."""
    def bad(name):
        raise ValueError(f"non-standard JSON constant {name}")
    return json.loads(data, parse_constant=bad)


@pytest.fixture(scope="module")
def run_mcap(default_dry_run):
    """The recording of the shared default-plan dry run (tests/rig/conftest.py: from 11 m/s with short windows,
    ground test included; ``test_run_cli.py`` checks its campaign): recorded once, read here."""
    rec = default_dry_run.rec
    assert default_dry_run.rc in (0, 3) and rec.exists()
    return rec


def standard_reader_messages(path) -> dict:
    """Every message through the standard ``mcap`` reader (summary and index): topic -> [(schema, log, seq, data)]."""
    from mcap.reader import make_reader

    out: dict = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count > 0
        for schema, channel, msg in reader.iter_messages():
            out.setdefault(channel.topic, []).append((schema, msg.log_time, msg.sequence, msg.data))
    return out


def check_foxglove(path) -> dict:
    """The schema check: Log channel against the well-known foxglove.Log schema, Plot channels against
    their own schemas (numbers per sample, log time = epoch + the sample's own time)."""
    msgs = standard_reader_messages(path)
    rd = RecordingReader(path)
    assert sum(len(v) for v in msgs.values()) == rd.report.messages
    # -- Log: the well-known schema, under its well-known name, every message valid
    log = msgs[LOG_TOPIC]
    schema = log[0][0]
    assert schema.name == "foxglove.Log" and schema.encoding == "jsonschema"
    assert json.loads(schema.data) == WELL_KNOWN_LOG
    validator = jsonschema.Draft7Validator(WELL_KNOWN_LOG)
    for _, log_time, _, data in log:
        m = _strict_json(data)
        validator.validate(m)
        assert set(m) >= {"timestamp", "level", "message", "name", "file", "line"}
        assert m["timestamp"]["sec"] * 10**9 + m["timestamp"]["nsec"] == log_time
    assert len(log) == len(msgs["/procedure/events"])
    # -- Plot: one message per sample of every batch channel, valid against its schema
    checked = {}
    for topic in ("/plot/accel", "/plot/tach/rpm"):
        rows = msgs[topic]
        sch = json.loads(rows[0][0].data)
        jsonschema.Draft7Validator.check_schema(sch)
        v = jsonschema.Draft7Validator(sch)
        fields = [k for k in sch["properties"] if k != "t_ns"]
        assert fields and all("number" in sch["properties"][k]["type"] for k in fields)
        decoded = [_strict_json(d) for _, _, _, d in rows]
        for m in decoded[:: max(len(decoded) // 200, 1)]:
            v.validate(m)
        log_times = np.array([lt for _, lt, _, _ in rows], dtype=np.int64)
        t_ns = np.array([m["t_ns"] for m in decoded], dtype=np.int64)
        assert np.array_equal(log_times, rd.epoch_ns + t_ns)          # plotted at the sample's own time
        batch_topic = topic[len("/plot"):]
        tb, cols = rd.batch(batch_topic)
        assert t_ns.size == tb.size and np.array_equal(np.sort(t_ns), tb)
        seq = np.array([s for _, _, s, _ in rows])
        assert np.array_equal(np.sort(seq), np.sort(cols["seq"]) & 0xFFFFFFFF)
        for k in fields:
            got = np.array([m[k] for m in decoded], dtype=float)[np.argsort(t_ns, kind="stable")]
            assert np.allclose(got, cols[k], rtol=1e-5, atol=0)          # 6 significant digits
        checked[topic] = len(rows)
    return {"messages": msgs, "plot": checked, "reader": rd}


def test_a_whirl_run_recording_passes_the_foxglove_schema_check(run_mcap):
    res = check_foxglove(run_mcap)
    rd = res["reader"]
    assert rd.epoch_ns == SIM_EPOCH_NS and rd.metadata["clock"]["epoch_ns"] == str(SIM_EPOCH_NS)
    # log times are Unix-epoch ns on a simulated run too (2025-01-01 onwards), in time order per topic
    for topic, rows in res["messages"].items():
        lt = np.array([r[1] for r in rows])
        assert lt.min() >= SIM_EPOCH_NS and lt.max() < SIM_EPOCH_NS + 3600 * 10**9, topic
    # the reader gives times back on the run's clock
    states = list(rd.raw_messages(["/procedure/state"]))
    assert states[0][1] < 10**12
    levels = [_strict_json(d)["level"] for *_, d in res["messages"][LOG_TOPIC]]
    events = rd.events()
    assert levels == [int(EventLevel[e["level"]]) for e in events]


def test_the_layout_names_recorded_topics_and_fields(run_mcap):
    layout = json.loads(LAYOUT.read_text(encoding="utf-8"))
    rd = RecordingReader(run_mcap)
    schemas = {c.topic: json.loads(rd.schemas[c.schema_id].data) for c in rd.channels.values()}
    ids = set()

    def walk(node):
        if isinstance(node, str):
            ids.add(node)
        else:
            walk(node["first"])
            walk(node["second"])
            assert 0 < node["splitPercentage"] < 100 and node["direction"] in ("row", "column")

    walk(layout["layout"])
    assert ids == set(layout["configById"])
    kinds = {i.split("!")[0] for i in ids}
    assert {"Plot", "StateTransitions", "RosOut"} <= kinds
    shown = []
    for pid, cfg in layout["configById"].items():
        for p in cfg.get("paths", []):
            topic, _, fld = p["value"].rpartition(".")
            assert topic in schemas, p["value"]
            assert fld in schemas[topic]["properties"], p["value"]
            shown.append(p["value"])
        if "topicToRender" in cfg:
            assert schemas[cfg["topicToRender"]]["title"] == "foxglove.Log"
    for need in ("/plot/accel.pitch_acc_rad_s2", "/plot/accel.yaw_acc_rad_s2", "/plot/tach/rpm.rotor_speed_rpm",
                 "/tunnel.speed_m_s", "/procedure/state.state"):
        assert need in shown


def test_real_clock_dates_log_times_with_the_calendar(tmp_path):
    import time

    clock = MonotonicClock()
    p = tmp_path / "hw.mcap"
    with Recorder(p, clock=clock) as rec:
        t = np.array([clock.now_ns()], dtype=np.int64)
        rec.write_item(SampleBatch("accel", t, np.array([[0.5, float("nan")]]), np.array([7]),
                                   ("pitch_acc_rad_s2", "yaw_acc_rad_s2")))
        rec.on_event(Event(int(t[0]), EventKind.INTERLOCK, "SAFE", 2, "tripped", {}, EventLevel.ERROR))
    msgs = standard_reader_messages(p)
    (_, lt, seq, data), = msgs["/plot/accel"]
    assert abs(lt - time.time_ns()) < 60 * 10**9 and seq == 7
    assert _strict_json(data) == {"t_ns": int(t[0]), "pitch_acc_rad_s2": 0.5, "yaw_acc_rad_s2": None}
    (_, lt_log, _, log), = msgs[LOG_TOPIC]
    m = _strict_json(log)
    assert m["level"] == 4 and m["message"] == "[SAFE] tripped" and lt_log == lt
    assert RecordingReader(p).batch("/plot/accel")[0][0] == t[0]          # back on the run's clock


@pytest.mark.parametrize("make", ["device", "fifo", "folder"])
def test_files_without_an_end_are_refused_before_reading(tmp_path, make):
    import os

    from whirlrig.rig.recording import RecordingError

    if make == "device":
        p = Path("/dev/zero")
    elif make == "fifo":
        p = tmp_path / "f.mcap"
        os.mkfifo(p)
    else:
        p = tmp_path
    if make == "fifo":
        fd = os.open(p, os.O_RDWR | os.O_NONBLOCK)         # a writer, so that opening for reading never blocks
    try:
        with pytest.raises(RecordingError, match="not a regular file|cannot read"):
            RecordingReader(p)
    finally:
        if make == "fifo":
            os.close(fd)


def test_the_reader_streams_a_large_recording_in_bounded_memory(tmp_path):
    import tracemalloc

    p = tmp_path / "big.mcap"
    names = tuple(f"c{i}" for i in range(8))
    rng = np.random.default_rng(0)
    with Recorder(p, plot_channels=False) as rec:
        for k in range(3000):                           # 60 s at 2 kHz, 8 values, 20 ms batches
            idx = np.arange(40 * k, 40 * k + 40)
            rec.write_item(SampleBatch("accel", idx * 500_000, rng.normal(size=(40, 8)), idx, names))
    size = p.stat().st_size
    tracemalloc.start()
    rd = RecordingReader(p)
    n = sum(1 for _ in rd.raw_messages(["/accel"]))
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert n == 3000 and size > 9e6
    assert peak < 0.25 * size, (peak, size)             # chunk by chunk, never the whole file
    # a record claiming more bytes than the file holds is a truncation, not an allocation
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(p.read_bytes()[: size // 2] + bytes([0x06]) + (10**15).to_bytes(8, "little"))
    rd2 = RecordingReader(cut)
    assert not rd2.complete and 0 < rd2.report.messages < 3000


@pytest.mark.slow
def test_the_main_job_recording_passes_the_foxglove_schema_check(tmp_path):
    """The README's main job (the whole rehearsal, about 40 s): standard reader and schema check."""
    rec = tmp_path / "dry.mcap"
    rc = whirl(["run", "demonstrator", "--rig", "flexible_pylon", "--backend", "sim", "--fast", "--record", str(rec),
                "--status-every", "0"])
    assert rc == 3
    res = check_foxglove(rec)
    assert res["plot"]["/plot/accel"] > 200_000
