"""MCAP recording: round trip, Foxglove-style JSON-schema channels, crash safety (SIGKILL) and recovery."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from whirlrig.rig.cli import main as whirl
from whirlrig.base.errors import RigError
from whirlrig.rig.recording import Recorder, RecordingError, RecordingReader, read_channels, recover
from whirlrig.base.samples import Sample, SampleBatch

NAMES = ("pitch_acc_rad_s2", "yaw_acc_rad_s2", "node1_z_m_s2", "node2_z_m_s2")


def batches(n_batches: int, fs: float = 2000.0, per: int = 40, k0: int = 0):
    for k in range(k0, k0 + n_batches):
        idx = np.arange(k * per, (k + 1) * per)
        t = (idx * 1e9 / fs).astype(np.int64)
        v = np.column_stack([np.sin(2 * np.pi * 2.0 * t / 1e9 + j) for j in range(len(NAMES))])
        yield SampleBatch("accel", t, v, idx, NAMES)


def write(path, seconds=3.0, close=True, **kw):
    rec = Recorder(path, fields=lambda ch, n: ("rotor_speed_rpm",) if ch == "tach.rpm" else tuple(f"v{i}" for i in range(n)),
                   **kw)
    rec.add_metadata("run", {"plan": "demonstrator", "software": "whirl-rig test"})
    rec.add_attachment("plan.yaml", "name: demonstrator\n", "application/yaml")
    n = int(seconds * 2000 / 40)
    for i, b in enumerate(batches(n)):
        rec(b)
        rec(Sample("tach.rpm", int(b.t_ns[0]), (2000.0 + i,), i))
    rec.write_json("/procedure/windows", int(1e9), {"request_id": 1, "step_index": 0, "v_set_m_s": 7.0,
                                                    "t0_ns": int(0.5e9), "t1_ns": int(1.5e9)})
    if close:
        rec.close()
    return rec


def test_round_trip_every_sample_with_counters_and_metadata(tmp_path):
    p = tmp_path / "a.mcap"
    write(p, 3.0)
    rd = RecordingReader(p)
    assert rd.complete and rd.report.truncated_bytes == 0 and not rd.report.problems
    t, cols = rd.batch("/accel")
    assert t.size == 6000 and np.array_equal(cols["seq"], np.arange(6000))
    assert np.allclose(cols["pitch_acc_rad_s2"], np.sin(2 * np.pi * 2.0 * t / 1e9))
    assert rd.metadata["run"]["plan"] == "demonstrator"
    assert rd.attachment_text("plan.yaml") == "name: demonstrator\n"
    assert rd.steps()[0].t0_s == 0.5
    # the standard mcap reader agrees (summary, index, statistics)
    from mcap.reader import make_reader

    with open(p, "rb") as f:
        s = make_reader(f).get_summary()
    # 150 accel batches + 150 rpm samples + 1 window, and one Plot message per accelerometer sample
    assert s.statistics.message_count == rd.report.messages == 2 * 150 + 1 + 6000
    assert s.statistics.chunk_count >= 3                       # closed at least every second of data


def test_channels_are_json_schema_with_json_messages_for_foxglove(tmp_path):
    p = tmp_path / "f.mcap"
    write(p, 1.0)
    rd = RecordingReader(p)
    for cid, ch in rd.channels.items():
        sch = rd.schemas[ch.schema_id]
        assert sch.encoding == "jsonschema" and ch.message_encoding == "json"
        schema = json.loads(sch.data)
        assert schema["type"] == "object"
    accel = next(c for c in rd.channels.values() if c.topic == "/accel")
    props = json.loads(rd.schemas[accel.schema_id].data)["properties"]
    assert set(props) == {"t_ns", "seq", *NAMES} and props["t_ns"]["items"]["type"] == "integer"
    msg = rd.messages("/accel")[0]
    assert set(msg) == set(props) and len(msg["t_ns"]) == 40
    rpm = rd.messages("/tach/rpm")[0]
    assert set(rpm) == {"t_ns", "seq", "rotor_speed_rpm"}


def test_an_unfinished_file_loses_at_most_the_open_chunk(tmp_path):
    p = tmp_path / "u.mcap"
    rec = write(p, 3.5, close=False)          # never closed: as if the process died here
    data = p.read_bytes()                    # what the OS has
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data)
    rd = RecordingReader(cut)
    assert not rd.complete and "no footer" in rd.report.problems[-1]
    t, _ = rd.batch("/accel")
    lost_s = 3.5 - (t[-1] + 1 / 2000 * 1e9) / 1e9
    assert 0.0 <= lost_s <= 1.0 + 0.02       # at most one chunk period (+ one batch) of data
    rec.close()


def test_a_file_cut_anywhere_keeps_every_complete_chunk(tmp_path):
    p = tmp_path / "c.mcap"
    write(p, 4.0)
    full = p.read_bytes()
    ref = RecordingReader(p).report.messages
    counts = []
    for frac in (0.3, 0.55, 0.8, 0.97):
        q = tmp_path / f"c{frac}.mcap"
        q.write_bytes(full[: int(len(full) * frac)])
        rd = RecordingReader(q)
        assert not rd.complete
        t, cols = rd.batch("/accel")
        assert np.array_equal(cols["seq"], np.arange(t.size))        # a prefix, no hole
        counts.append(rd.report.messages)
    assert counts == sorted(counts) and counts[-1] <= ref


def test_a_damaged_chunk_is_skipped_and_the_rest_recovered(tmp_path):
    p = tmp_path / "d.mcap"
    write(p, 4.0, compression="none")
    raw = bytearray(p.read_bytes())
    i = raw.find(b"pitch_acc_rad_s2", raw.find(b"pitch_acc_rad_s2", 2000) + 100)   # inside a message of a chunk
    raw[i + 30] ^= 0xFF
    q = tmp_path / "d2.mcap"
    q.write_bytes(bytes(raw))
    rd = RecordingReader(q)
    assert rd.report.bad_chunks == 1 and any("CRC" in x or "crc" in x.lower() for x in rd.report.problems)
    assert rd.report.messages > 0


def test_read_channels_resolves_names_steps_and_windows(tmp_path):
    p = tmp_path / "r.mcap"
    write(p, 3.0)
    t, ch = read_channels(p, ["pitch", "accel.yaw_acc_rad_s2", "rpm"], step=0)
    assert t[0] >= 0.5 and t[-1] < 1.5 and t.size == 2000
    assert set(ch) == {"pitch", "accel.yaw_acc_rad_s2", "rpm"}
    assert np.all(np.diff(ch["rpm"]) >= 0) and 2000 <= ch["rpm"].min()        # interpolated onto the accel times
    t2, _ = read_channels(p, ["pitch"], window=(2.0, 2.5))
    assert t2.size == 1000
    with pytest.raises(RecordingError, match="channel 'roll' not found"):
        read_channels(p, ["roll"])
    with pytest.raises(RecordingError, match="no acquisition window for step 4 \\(step_index 3"):
        read_channels(p, ["pitch"], step=3)


def test_not_an_mcap_file(tmp_path):
    q = tmp_path / "x.mcap"
    q.write_bytes(b"hello world, not mcap")
    with pytest.raises(RigError, match="not an MCAP file"):
        RecordingReader(q)


CHILD = textwrap.dedent("""
    import sys
    import numpy as np
    from whirlrig.base.bus import RecorderSink, ThreadedSink
    from whirlrig.rig.recording import Recorder
    from whirlrig.base.samples import SampleBatch, Sample
    names = ("pitch_acc_rad_s2", "yaw_acc_rad_s2", "node1_z_m_s2", "node2_z_m_s2")
    rec = Recorder(sys.argv[1])
    rec.add_metadata("run", {"plan": "killed"})
    threaded = sys.argv[2] == "threaded"           # behind the bus's threaded sink, as in a run (issue 9)
    write = ThreadedSink(RecorderSink(rec), name="recorder") if threaded else rec
    k = 0
    while True:                       # 2 kHz, 4 channels, 20 ms batches, data time only
        idx = np.arange(k * 40, (k + 1) * 40)
        t = (idx * 500_000).astype(np.int64)
        write(SampleBatch("accel", t, np.random.default_rng(k).normal(size=(40, 4)), idx, names))
        write(Sample("tach.rpm", int(t[0]), (2000.0,), k))
        k += 1
        while threaded and write.stats()["queued"]:  # the writer thread has it (as in a quiet run)
            pass
        print((k * 40) / 2000.0, flush=True)        # seconds of data written
        if sys.stdin.readline() != "go\\n":          # lock-step with the parent, which kills us at some point
            break
""")


@pytest.mark.parametrize("mode", ["direct", "threaded"])
def test_a_recording_process_killed_with_sigkill_is_recovered(tmp_path, mode):
    p = tmp_path / "killed.mcap"
    script = tmp_path / "child.py"
    script.write_text(CHILD)
    proc = subprocess.Popen([sys.executable, str(script), str(p), mode], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True, bufsize=1)
    written = 0.0
    try:
        while written < 3.3:
            line = proc.stdout.readline()
            assert line, "the child died early"
            written = float(line)
            if written < 3.3:
                proc.stdin.write("go\n")
                proc.stdin.flush()
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    rd = RecordingReader(p)
    assert not rd.complete
    t, cols = rd.batch("/accel")
    recovered = (t[-1] + 500_000) / 1e9
    lost = written - recovered
    assert 0.0 <= lost <= 1.02, f"lost {lost:.3f} s of data"
    assert np.array_equal(cols["seq"], np.arange(t.size))
    # whirl recover rewrites it complete and indexed
    out = tmp_path / "recovered.mcap"
    assert whirl(["recover", str(p), "-o", str(out)]) == 0
    from mcap.reader import make_reader

    with open(out, "rb") as f:
        r = make_reader(f)
        s = r.get_summary()
        assert s.statistics.message_count == rd.report.messages
        assert sum(1 for _ in r.iter_messages(topics=["/accel"])) == t.size // 40
    rd2 = RecordingReader(out)
    assert rd2.complete and rd2.metadata["recovery"]["source_complete"] == "false"
    assert rd2.metadata["run"]["plan"] == "killed"
    with pytest.raises(RecordingError, match="different file"):
        recover(out, out)
