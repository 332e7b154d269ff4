"""The library's run: ``build_session(rig, plan, backend)`` -> ``Session.run()``, with sinks subscribed.

``whirl run`` is one front end of it (its end-to-end test is ``test_run_cli.py``; the fault matrix
runs it in real processes). Here: the API a notebook uses, that sinks only ever see the bus, that a
failing sink never stops the run, and that the devices are closed last and always.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from whirlrig.base.bus import Record
from whirlrig.base.errors import ConfigError
from whirlrig.base.samples import SampleBatch
from whirlrig.procedures.commands import Assessment
from whirlrig.procedures.commands import PredictionSummary
from whirlrig.rig.offline import analyze
from whirlrig.rig.recorded import Recording
from whirlrig.rig.recording import RecordingReader
from whirlrig.rig.session import build_session

#: two short steps at 7 and 7.5 m/s (below V_crit: the plan is done), rigid blades (fast prediction); no ground test
#: (the scenario this was written for, before the default campaign began with one: issue 11); a 50 ms tick (the
#: loop's period: the samples, their windows and the assessments do not depend on it; 40 % less CPU than 20 ms)
SHORT = ["plan.ground_test.enabled=false", "plan.tunnel.steps.range.start_m_s=7.0", "plan.tunnel.steps.range.stop_m_s=7.5", "plan.acquisition.dwell_s=10",
         "plan.tunnel.settle_time_s=2", "plan.rotor.settle_time_s=1", "plan.safety.rest_timeout_s=20", "plan.safety.tick_s=0.05",
         "model.shape_functions={in_plane_h: 0, traction_w: 0, out_of_plane_v: 0, torsion_t: 0}"]


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    """One short campaign through the library, with three sinks: the assessments, every item's type, a bug."""
    path = tmp_path_factory.mktemp("session") / "s.mcap"
    session = build_session("flexible_pylon", "demonstrator", "sim", overrides=SHORT, seed=2, record=path)
    assessments, kinds, opened = [], set(), []

    def broken(item):
        raise RuntimeError("a user's callback with a bug")

    session.subscribe(assessments.append, topic="assessment")
    session.subscribe(lambda item: kinds.add(type(item).__name__), name="all")
    session.subscribe(broken)
    result = session.run(on_start=lambda s: opened.append((s.devices, s.devices.accel.is_open)))
    return SimpleNamespace(path=path, session=session, result=result, assessments=assessments, kinds=kinds,
                           opened=opened)


def test_a_session_runs_the_plan_and_every_sink_sees_the_bus(short_run):
    session, result, assessments, kinds = short_run.session, short_run.result, short_run.assessments, short_run.kinds
    assert result.exit_code == 0 and result.outcome == "done" and result.final_state == "DONE"
    assert all(isinstance(a, Assessment) for a in assessments) and assessments == result.assessments
    assert len(assessments) == 2 and all(a.mode("backward") is not None for a in assessments)
    assert {"SampleBatch", "Sample", "Record"} <= kinds
    assert any("broken failed" in m and "the run goes on without it" in m for m in result.messages), result.messages
    devs, was_open = short_run.opened[0]
    assert was_open and not devs.accel.is_open and not devs.pwm.is_open and session.devices is None
    rd = RecordingReader(short_run.path)
    assert rd.complete and rd.metadata["outcome"]["outcome"] == "done" and len(rd.assessments()) == 2
    assert rd.metadata["run"]["fast"] == "true" and "SimAccelerometers" in rd.metadata["devices"]["accel"]
    with pytest.raises(RuntimeError, match="runs once"):
        session.run()


def test_the_recording_opens_with_its_steps_channels_rig_plan_and_prediction(short_run):
    rec = Recording.open(short_run.path)
    assert rec.complete and rec.outcome["outcome"] == "done" and len(rec.assessments()) == 2
    steps = rec.steps()
    assert [s.step_index for s in steps] == [0, 1] and [round(s.v_set_m_s, 1) for s in steps] == [7.0, 7.5]
    assert abs(steps[1].v_m_s - 7.5) < 0.2 and abs(steps[1].rpm - 2000.0) < 20.0 and steps[1].duration_s == pytest.approx(10, abs=0.1)
    t, ch = rec.channels("pitch", "yaw", "rpm", step=1)
    assert np.array_equal(t, steps[1].t_s) and np.array_equal(ch["pitch"], steps[1].pitch)
    assert abs(np.mean(ch["rpm"]) - 2000.0) < 20.0
    t_all, cols = rec.arrays("/tunnel")
    assert t_all.size == cols["speed_m_s"].size > 100 and np.all(np.diff(t_all) >= 0)
    try:                                       # pandas is optional: a DataFrame when it is there, else a clear error
        import pandas  # noqa: F401
    except ImportError:
        with pytest.raises(ImportError, match="needs pandas"):
            rec.frame("/tunnel")
    else:
        df = rec.frame("/tunnel")
        assert list(df["speed_m_s"]) == list(cols["speed_m_s"]) and df.index.name == "t_s"
    assert rec.rig().name == "flexible_pylon" and rec.plan(rec.rig()).name == "demonstrator"
    pred = rec.prediction
    assert isinstance(pred, PredictionSummary) and pred.to_json() == short_run.session.runner._prediction.to_json()
    # the procedure predicts over the plan's speeds +-1 m/s (6-8.5 m/s here): no onset below 8.5 m/s
    assert pred.v_crit_m_s is None and pred.mode("backward") is not None
    assert pred.mode("backward").v_m_s[0] == 6.0 and pred.mode("backward").v_m_s[-1] == 8.5
    res = analyze(rec)                          # the offline analysis re-identifies what the run found
    assert res.model_name == "rigid-blade" and [s.record.step_index for s in res.steps] == [0, 1]
    for s, a in zip(res.steps, short_run.result.assessments):
        assert s.selected["backward"].frequency_hz == pytest.approx(a.mode("backward").frequency_hz, rel=1e-3)
        assert s.run["request_id"] == a.request_id


def test_the_online_and_the_offline_assessment_of_a_step_are_one(short_run):
    """The run's step assessment and analyze()'s, on the same windows, give the same damping (issue 12)."""
    res = analyze(Recording.open(short_run.path))
    online = short_run.result.assessments
    assert len(res.steps) == len(online) == 2
    for s, a in zip(res.steps, online):
        assert (s.record.step_index, s.run["request_id"]) == (a.step_index, a.request_id)
        assert round(s.record.t0_s * 1e9) == a.t0_ns and round(s.record.t1_s * 1e9) == a.t1_ns   # the same window
        for whirl in ("backward", "forward"):
            on, off = a.mode(whirl), s.assessment.check(whirl).measured
            assert off is s.selected[whirl] and on is not None
            assert off.damping_ratio == pytest.approx(on.damping_ratio, rel=1e-9, abs=1e-12)
            assert off.damping_ratio_std == pytest.approx(on.damping_ratio_std, rel=1e-9)
            assert off.frequency_hz == pytest.approx(on.frequency_hz, rel=1e-12)


def test_the_devices_and_the_recording_are_closed_when_the_run_fails_to_start(tmp_path):
    session = build_session("flexible_pylon", "demonstrator", "sim", overrides=SHORT, record=tmp_path / "f.mcap")
    seen = []

    def fail(s):
        seen.append(s.devices)
        raise RuntimeError("the front end failed")

    with pytest.raises(RuntimeError, match="front end failed"):
        session.run(on_start=fail)
    assert not seen[0].pwm.is_open and not seen[0].tunnel.is_open and not session.recorder.is_open
    assert RecordingReader(tmp_path / "f.mcap").complete


def test_bad_input_fails_before_anything_opens(tmp_path):
    path = tmp_path / "never.mcap"
    with pytest.raises(ValueError, match="unknown session hook.*nonsense"):
        build_session("flexible_pylon", "demonstrator", "sim", record=path, hooks={"nonsense": print})
    with pytest.raises(ValueError, match="backend must be one of sim, wire, hardware"):
        build_session("flexible_pylon", "demonstrator", "simulated", record=path)
    with pytest.raises(ConfigError, match="simulated: pwm sim://"):
        build_session("flexible_pylon", "demonstrator", "hardware", record=path)
    with pytest.raises(ConfigError, match="devices.accel.url.*did you mean 'can://'"):
        build_session("flexible_pylon", "demonstrator", "sim", record=path, overrides=["devices.accel.url=cam://x"])
    assert not path.exists()


def test_a_sink_on_one_channel_gets_its_samples(tmp_path):
    session = build_session("flexible_pylon", "demonstrator", "sim", overrides=SHORT + ["plan.acquisition.dwell_s=4"],
                            max_duration_s=12.0)
    batches = []
    session.subscribe(batches.append, topic="accel")
    result = session.run()
    assert result.trip is not None and result.trip.interlock == "run_watchdog" and result.final_state == "SAFE"
    assert batches and all(isinstance(b, SampleBatch) and b.channel == "accel" for b in batches)
    assert not any(isinstance(b, Record) for b in batches) and session.record_path is None
