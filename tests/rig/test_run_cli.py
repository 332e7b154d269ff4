"""``whirl run`` end to end on the digital twin in simulated time, and its argument handling."""

from __future__ import annotations

import json

import numpy as np
import pytest

from whirlrig.rig.cli import main as whirl
from whirlrig.rig.commands.run import default_recording_path, split_overrides
from whirlrig.rig.recording import RecordingReader, read_channels

ONSET_TRIPS = {"damping", "acceleration", "margin_predicted_v_crit", "margin_extrapolated_v_crit"}



def _check_dry_run(tmp_path, rc, out, rec, rrd=None):
    assert rc == 3, out                          # SAFE by an interlock, never DONE past V_crit
    summary = json.loads(out.strip().splitlines()[-1])
    assert summary["outcome"] == "safe" and summary["trip"] in ONSET_TRIPS, summary
    rd = RecordingReader(rec)
    assert rd.complete and rd.report.truncated_bytes == 0
    pred = json.loads(rd.attachments["prediction.json"][1])
    vc = pred["v_crit_m_s"]
    assert vc is not None and 10.5 < vc < 13.0
    trip_v = summary["last_v_m_s"]
    # the rig is stopped at the step just past (or at) the backward mode's onset
    assert abs(trip_v - vc) <= 0.6, (trip_v, vc)
    # never a runaway: the pylon's acceleration stayed bounded and the rotor came down
    t, cols = rd.batch("/accel")
    assert t.size > 0 and np.all(np.diff(cols["seq"]) == 1) and summary["lost"] == 0
    # (the 0.25 s after each tap excluded: on the beam twin (issue 11) the contact's feed-through and the ring of
    # the tube's higher bending modes reach 35-37 rad/s2 raw, 20 rad/s2 0.1 s later, not a growth; the interlocks
    # see the whirl band, where a tap is a few rad/s2)
    taps = np.array([e["t_ns"] for e in rd.events() if (e.get("data") or {}).get("command") == "Excite"])
    after = (t[:, None] - taps[None, :]) if taps.size else np.full((t.size, 1), -1)
    contact = np.any((after >= 0) & (after < 250_000_000), axis=1)
    assert np.max(np.abs(cols["pitch_acc_rad_s2"][~contact])) < 30.0
    tr, rpm = rd.batch("/tach/rpm")
    assert rpm["rotor_speed_rpm"][-1] < 2000 * 0.5
    states = [m["state"] for m in rd.messages("/procedure/state")]
    # the default campaign starts with its ground test (issue 11): rotor still, then spun up, tunnel off; the
    # model update; then the spin-up for the tunnel steps
    assert states[:3] == ["PREFLIGHT", "GROUND_TEST", "SET_SPEED"] and states[-1] == "SAFE"
    i = states.index("UPDATE_MODEL")
    assert states[i + 1:i + 3] == ["SPIN_UP", "SET_SPEED"] and states[:i].count("SPIN_UP") == 3
    assert {"rig.yaml", "plan.yaml", "prediction.json", "prediction.updated.json"} <= set(rd.attachments)
    assert rd.metadata["run"]["software"].startswith("whirl-rig") and rd.metadata["outcome"]["outcome"] == "safe"
    # the analysis windows read back for every assessed step
    for w in rd.steps():
        ts, ch = read_channels(rd, ["pitch", "yaw"], step=w.step_index)
        assert ts.size > 1000
    assert len(rd.assessments()) == summary["steps_assessed"] >= 1
    if rrd is not None:
        assert rrd.read_bytes()[:4] == b"RRF2" and rrd.stat().st_size > 100_000


def test_whirl_run_dry_run_stops_just_past_the_onset(tmp_path, default_dry_run):
    # the run (the default plan from 11 m/s, ground test included) is tests/rig/conftest.py's, shared with the
    # Foxglove checks of its recording
    run = default_dry_run
    rec, rrd = run.rec, run.rrd
    assert "rig SAFE" in run.err and "interlock" in run.err
    assert "[ACQUIRE" in run.out and "V_crit pred" in run.out
    _check_dry_run(tmp_path, run.rc, run.out, rec, rrd)
    # issue 9: SAFE is the rig confirmed at rest, with the stop reported step by step
    summary = json.loads(run.out.strip().splitlines()[-1])
    assert summary["final_state"] == "SAFE" and summary["stop"]["zero_s"] == 0.0 and summary["stop"]["zero_acked"]
    assert 2.0 < summary["stop"]["rest_s"] < 60.0 and "(tachometer)" in summary["rest"]
    assert "stop: trip -> first reduced command 0 ms -> zero command (STOP, acknowledged) 0 ms -> rotor at rest" in run.err
    md = RecordingReader(rec).metadata["outcome"]
    assert md["final_state"] == "SAFE" and float(md["trip_to_rest_s"]) == pytest.approx(summary["stop"]["rest_s"])


@pytest.mark.slow
def test_whirl_run_full_default_plan_dry_run(tmp_path, capsys):
    rec = tmp_path / "full.mcap"
    rc = whirl(["run", "demonstrator", "--rig", "flexible_pylon", "--backend", "sim", "--fast", "--seed", "1",
                "--record", str(rec), "--no-viewer", "--status-every", "0", "--json"])
    _check_dry_run(tmp_path, rc, capsys.readouterr().out, rec)


def test_bad_plan_override_is_a_clear_error(capsys):
    rc = whirl(["run", "demonstrator", "--rig", "flexible_pylon", "--fast", "--set", "plan.limits.accel_peak_rad_s2=-1"])
    err = capsys.readouterr().err
    assert rc == 2 and "limits.accel_peak_rad_s2" in err and "positive" in err


def test_fast_needs_a_simulated_backend(capsys):
    rc = whirl(["run", "demonstrator", "--rig", "flexible_pylon", "--fast", "--backend", "hardware"])
    assert rc == 2 and "--backend sim" in capsys.readouterr().err


def test_overrides_are_split_between_rig_and_plan():
    rig, plan = split_overrides(["pylon.length_m=0.12", "plan.limits.min_damping_ratio=0.003"])
    assert rig == ["pylon.length_m=0.12"] and plan == ["limits.min_damping_ratio=0.003"]


def test_default_recording_path_names_plan_and_time():
    p = default_recording_path("demonstrator")
    assert p.parent.name == "recordings" and p.name.startswith("demonstrator-") and p.suffix == ".mcap"
    assert len(p.stem.split("-", 1)[1]) == len("20260101-120000")


@pytest.mark.parametrize("target", ["/dev/full", "FILE/inside.mcap"])
def test_a_recording_that_cannot_be_written_is_a_clear_error_before_any_device_opens(tmp_path, capsys, target):
    (tmp_path / "FILE").write_text("a file, not a folder")
    path = target if target.startswith("/") else str(tmp_path / target)
    rc = whirl(["run", "demonstrator", "--rig", "flexible_pylon", "--fast", "--record", path])
    err = capsys.readouterr().err
    assert rc == 2 and "recording" in err and "cannot" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
