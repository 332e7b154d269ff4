"""The bus's threaded sink (issue 9): the recorder's work off the safety loop, overflow reported, failures kept."""

from __future__ import annotations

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
