"""The bus's threaded sink (issue 9): the recorder's work off the safety loop, overflow reported, failures kept."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import threading

import numpy as np

from whirlrig.base.bus import PROCEDURE_TOPICS, AcquisitionBus, Record, RecorderSink, ThreadedSink
from whirlrig.base.samples import Sample, SampleBatch
from whirlrig.rig.recording import Recorder, RecordingReader


def test_items_arrive_in_order_and_close_delivers_the_rest():
    got = []
    sink = ThreadedSink(got.append, name="t")
    for i in range(1000):
        sink(i)
    assert sink.close() and got == list(range(1000)) and sink.delivered == 1000 and sink.dropped == 0


def test_a_full_queue_is_counted_and_reported_never_blocking():
    gate = threading.Event()
    full = []
    sink = ThreadedSink(lambda item: gate.wait(10), name="slow", maxsize=4, on_overflow=full.append)
    for i in range(20):
        sink(i)                                   # the consumer is stuck: the publisher never waits
    assert sink.dropped >= 15 and len(full) == sink.dropped and full[0] is sink
    assert sink.stats()["dropped"] == sink.dropped and sink.stats()["high_water"] == 4
    gate.set()
    assert sink.close()


def test_back_pressure_instead_of_drops_in_simulated_time():
    got = []
    sink = ThreadedSink(lambda x: got.append(x), name="sim", maxsize=2, block_s=5.0)
    for i in range(500):
        sink(i)
    assert sink.close() and sink.dropped == 0 and got == list(range(500))


def test_a_failing_consumer_is_kept_as_the_error_and_close_still_runs():
    closed = []

    def consumer(x):
        if x == 3:
            raise OSError(28, "No space left on device")

    sink = ThreadedSink(consumer, name="rec", close=lambda: closed.append(True))
    for i in range(10):
        sink(i)
    assert sink.close()
    assert sink.failed and "No space left on device" in sink.error_text
    assert sink.delivered == 3 and sink.discarded == 7 and closed == [True]


def test_a_stuck_consumer_does_not_hold_up_the_close():
    gate = threading.Event()
    sink = ThreadedSink(lambda x: gate.wait(30), name="stuck")
    sink(1)
    assert sink.close(timeout_s=0.2) is False and "still busy" in sink.close_error
    gate.set()


def test_the_recorder_sees_samples_and_records_through_one_door(tmp_path):
    path = tmp_path / "one.mcap"
    bus = AcquisitionBus()
    bus.describe("tach.rpm", ("rotor_speed_rpm",))
    sink = ThreadedSink(RecorderSink(Recorder(path), fields=bus.fields, status_period_s=1.0), name="recorder")
    bus.subscribe(sink, name="recorder")
    for k in range(300):                              # 3 s at 100 Hz
        t = k * 10_000_000
        bus.publish(SampleBatch("accel", np.array([t]), np.array([[0.1 * k, 0.0]]), np.array([k]),
                                ("pitch_acc_rad_s2", "yaw_acc_rad_s2")))
        bus.publish(Record("message", PROCEDURE_TOPICS["status"], t, {"state": "ACQUIRE"}))
    bus.publish(Sample("tach.rpm", 0, (2000.0,), 1))
    bus.publish(Record("message", PROCEDURE_TOPICS["events"], 5, {"message": "x"}))
    bus.publish(Record("attachment", "prediction.json", 5, b'{"v_crit_m_s": 11.9}'))
    bus.publish(Record("metadata", "outcome", 5, {"outcome": "safe"}))
    sink.close()
    rd = RecordingReader(path)
    assert rd.complete and rd.metadata["outcome"]["outcome"] == "safe" and "prediction.json" in rd.attachments
    assert len(rd.messages(PROCEDURE_TOPICS["status"])) == 3                  # once per second of run time
    assert len(rd.events()) == 1 and rd.batch("/accel")[0].size == 300 and rd.report.chunks >= 3
    assert bus.stats().records[PROCEDURE_TOPICS["status"]] == 300 and bus.stats().total_published == 301


CHILD = textwrap.dedent("""
    import sys
    import numpy as np
    from whirlrig.base.bus import RecorderSink, ThreadedSink
    from whirlrig.rig.recording import Recorder
    from whirlrig.base.samples import SampleBatch
    names = ("pitch_acc_rad_s2", "yaw_acc_rad_s2", "node1_z_m_s2", "node2_z_m_s2")
    sink = ThreadedSink(RecorderSink(Recorder(sys.argv[1])), name="recorder")
    k = 0
    while True:                       # 2 kHz, 4 channels, 20 ms batches, through the threaded sink
        idx = np.arange(k * 40, (k + 1) * 40)
        t = (idx * 500_000).astype(np.int64)
        sink(SampleBatch("accel", t, np.random.default_rng(k).normal(size=(40, 4)), idx, names))
        k += 1
        while sink.stats()["queued"]:             # lock-step: the writer thread has it (as in a quiet run)
            pass
        print((k * 40) / 2000.0, flush=True)
        if sys.stdin.readline() != "go\\n":
            break
""")


def test_kill_9_through_the_threaded_recorder_loses_at_most_about_a_second(tmp_path):
    p = tmp_path / "killed.mcap"
    script = tmp_path / "child.py"
    script.write_text(CHILD)
    proc = subprocess.Popen([sys.executable, str(script), str(p)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            text=True, bufsize=1)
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
    rd = RecordingReader(p)
    t, cols = rd.batch("/accel")
    lost = written - (t[-1] + 500_000) / 1e9
    assert 0.0 <= lost <= 1.02, f"lost {lost:.3f} s of data"
    assert np.array_equal(cols["seq"], np.arange(t.size))
