"""``whirl analyze`` on recordings of the simulated rig (the digital twin), finished and crashed.

The recordings are made here with the simulated devices (``open_rig_devices(backend="sim")``),
the project's :class:`Recorder`, the PI speed loop and the procedure's own assessor, scripted step
by step (tunnel speed, settle, tap, acquisition window), so the test does not depend on the plan
format: the files hold what ``whirl run --record`` writes (sample channels, ``/procedure/windows``,
``/procedure/state``, ``/procedure/assessment``, the rig and plan as attachments).

The twin's truth is its own state matrix: the identified modes are checked against the twin's
eigenvalues at the measured speed and rpm, the extrapolated V_crit against the flutter speed of the
twin's model (the rigid-blade model of the rig, ``sim.flexible_blades: false``).
"""

from __future__ import annotations

import io
import json
import math
from contextlib import redirect_stdout
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import yaml

from whirlrig.rig.cli import main

V_STEPS = (7.0, 8.0, 9.0, 10.0)
RPM = 2000.0
TAP_N_M_S = 0.01          # a firm tap: ~2.5 deg pylon-tip amplitude (the demonstrator plan uses 0.004)
PLAN = {"name": "analyze-test", "acquisition": {"method": "auto", "band_hz": [0.8, 6.0]}}


def _clean(x):
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items() if v is not None and not str(k).startswith("_")}
    if isinstance(x, list):
        return [_clean(v) for v in x]
    return x


def scripted_run(path, rig, steps, *, tap=TAP_N_M_S, settle_s=20.0, dwell_s=20.0, plan=None, assess=False,
                 crash=None, seed=3, tick_s=0.05):
    """Run ``steps`` [(V m/s, rpm)] on the twin and record them like ``whirl run --record``.

    ``tick_s``: the loop's period (device polls, PI update, recorder tick). 50 ms, as the plans' ``safety.tick_s``
    in the other short runs of these tests, rather than the 20 ms default: the twin steps its physics at its own
    rate whatever the poll period, so the samples, the windows and the identification do not depend on it; the PI
    loop runs at that period in those runs too (about 40 % less CPU than 20 ms).

    ``crash=(step, seconds, path)``: copy the file as it is on disk ``seconds`` into that step's
    acquisition (no close, no flush: what a killed process leaves) plus a torn partial record.
    Returns the twin (its truth) and the resolved rig.
    """
    from whirlrig.drivers.rigset import open_rig_devices
    from whirlrig.drivers.speed_control import RotorSpeedControl, duty_map_from_motor
    from whirlrig.procedures.assess import Assessor
    from whirlrig.procedures.commands import RequestAssessment
    from whirlrig.base.bus import AcquisitionBus, WindowBuffer
    from whirlrig.base.bus import PROCEDURE_TOPICS
    from whirlrig.rig.recording import Recorder

    devs = open_rig_devices(rig, "sim", seed=seed)
    bus = AcquisitionBus()
    bus.describe("tach.rpm", devs.tach.NAMES)
    bus.describe("tunnel", devs.tunnel.NAMES)
    bus.describe("pwm.status", devs.pwm.STATUS_NAMES)
    rec = Recorder(path, fields=bus.fields)
    bus.subscribe(rec, name="recorder")
    buf = WindowBuffer(dwell_s + 10.0)
    bus.subscribe(buf, name="windows")
    rec.add_attachment("rig.yaml", yaml.safe_dump(_clean(rig.to_dict()), sort_keys=False), "application/yaml")
    if plan is not None:
        rec.add_attachment("plan.yaml", yaml.safe_dump(plan), "application/yaml")
    assessor = Assessor(SimpleNamespace(method="auto", band_hz=(plan or PLAN)["acquisition"]["band_hz"],
                                        rotor_speed_rpm=RPM), str(rig.operating.rotation)) if assess else None
    for d in (devs.pwm, devs.tach, devs.accel, devs.tunnel):
        d.open()
    clk = devs.clock
    loop = RotorSpeedControl(devs.pwm, devs.tach, clk, feedforward=duty_map_from_motor(devs.twin.motor_constants, 24.0))
    spinning = False

    def run_for(seconds, crash_at=None):
        for k in range(int(round(seconds / tick_s))):
            clk.sleep(tick_s)
            bus.publish_many(devs.poll())
            if spinning:
                loop.update()
            rec.tick(clk.now_ns())
            if crash_at is not None and k == int(round(crash_at[1] / tick_s)):
                data = Path(path).read_bytes()
                Path(crash_at[2]).write_bytes(data + b"\x05\x40\x00\x00\x00\x00\x00\x00\x00\x01\x02")

    run_for(1.0)
    for i, (v, rpm) in enumerate(steps):
        if rpm > 0:
            if not spinning:
                loop.start(rpm)
                spinning = True
            else:
                loop.set_target(rpm)
        if v > 0:
            devs.tunnel.set_speed(v)
        run_for(settle_s if (v > 0 or rpm > 0) else 2.0)
        t0 = clk.now_ns()                     # the machine's window starts at EXCITE, before the tap
        rec.write_json(PROCEDURE_TOPICS["state"], t0, {"state": "EXCITE", "from": "SETTLE", "step": i})
        devs.twin.tap(tap, tap)
        run_for(tick_s)
        rec.write_json(PROCEDURE_TOPICS["state"], clk.now_ns(), {"state": "ACQUIRE", "from": "EXCITE", "step": i})
        run_for(dwell_s - tick_s, crash if (crash is not None and crash[0] == i) else None)
        t1 = clk.now_ns()
        rec.write_json(PROCEDURE_TOPICS["windows"], t1, {"request_id": i + 1, "step_index": i, "v_set_m_s": v,
                                                          "t0_ns": t0, "t1_ns": t1})
        rec.write_json(PROCEDURE_TOPICS["state"], t1, {"state": "ASSESS", "from": "ACQUIRE", "step": i})
        if assessor is not None:
            a = assessor(RequestAssessment(i + 1, i, v, t0, t1), buf, None)
            rec.write_json(PROCEDURE_TOPICS["assessment"], t1, a.to_json())
    rec.add_metadata("outcome", {"outcome": "done", "reason": "scripted test run", "final_state": "DONE"})
    rec.close()
    devs.close()
    return devs.twin


def cli(*argv) -> tuple[int, str]:
    out = io.StringIO()
    with redirect_stdout(out):
        code = main([str(a) for a in argv])
    return code, out.getvalue()


@pytest.fixture(scope="module")
def tunnel_run(tmp_path_factory):
    from whirlrig.base.config import load_rig

    d = tmp_path_factory.mktemp("analyze")
    rig = load_rig("flexible_pylon", ["sim.seed=11", "sim.truth.pylon_model=as_rig"])   # twin = the prediction
    twin = scripted_run(d / "tunnel.mcap", rig, [(v, RPM) for v in V_STEPS], plan=PLAN, assess=True,
                        crash=(3, 12.0, d / "crashed.mcap"))
    return SimpleNamespace(dir=d, path=d / "tunnel.mcap", crashed=d / "crashed.mcap", twin=twin, rig=rig)


@pytest.fixture(scope="module")
def analyzed(tunnel_run):
    """One CLI run with --json and --report (the two outputs are checked by separate tests)."""
    rep = tunnel_run.dir / "report"
    code, out = cli("analyze", tunnel_run.path, "--rigid-blades", "--json", "--report", rep, "--html")
    assert code == 0
    return json.loads(out), rep


def twin_v_crit(rig) -> float:
    """Flutter speed of the twin's model (the rigid-blade model of the rig, nominal pylon)."""
    from whirlrig.predictions.model import build_model, rpm_to_rad_s
    from whirlrig.predictions.predict import predict

    p = predict(build_model(rig, flexible=False), np.arange(9.0, 14.01, 0.25), rpm_to_rad_s(RPM), rpm=RPM)
    return p.v_crit_m_s


def test_modes_per_step_match_the_twin(tunnel_run, analyzed):
    out, _ = analyzed
    assert out["complete"] is True
    assert [s["step"] for s in out["steps"]] == [0, 1, 2, 3]
    for s, v_set in zip(out["steps"], V_STEPS):
        assert s["v_m_s"] == pytest.approx(v_set, abs=0.1)          # measured mean, tunnel settled
        assert s["rpm"] == pytest.approx(RPM, abs=5.0)
        ev = tunnel_run.twin.whirl.eigenvalues(s["v_m_s"], s["rpm"])
        ev = ev[ev.imag > 0]
        truth = sorted((e.imag / (2 * math.pi), -e.real / abs(e)) for e in ev)     # backward (low) first
        for tag, (f_true, z_true) in zip(("backward", "forward"), truth):
            m = s["selected"][tag]
            assert m is not None, (s["step"], tag, s["modes"])
            assert m["frequency_hz"] == pytest.approx(f_true, rel=5e-3)
            # turbulence on top of the tap biases a free-decay estimate; 25 % (or 0.25 % points)
            assert abs(m["damping_ratio"] - z_true) < max(0.25 * z_true, 0.0025), (s["step"], tag, m, z_true)
            p = s["predicted"][tag]
            # the prediction is the twin's own model at the measured point: nearly its truth
            assert p["frequency_hz"] == pytest.approx(f_true, rel=2e-3)
            assert p["damping_ratio"] == pytest.approx(z_true, abs=5e-4)
        # the run's own (online) result is shown next to the re-identification
        assert s["run"] is not None and s["run"]["step_index"] == s["step"]
        assert any(m["name"] == "backward" for m in s["run"]["modes"])


def test_v_crit_extrapolated_and_predicted(tunnel_run, analyzed):
    out, _ = analyzed
    vc = out["v_crit"]
    truth = twin_v_crit(tunnel_run.rig)
    assert 11.0 < truth < 13.0
    assert vc["predicted_m_s"] == pytest.approx(truth, abs=0.02)
    assert vc["extrapolated_m_s"] is not None
    # issue 5: from steps at 7-10 m/s, within 0.5 m/s of the twin's true V_crit (measured: 11.85 vs 11.87 m/s)
    assert abs(vc["extrapolated_m_s"] - truth) < 0.5, (vc, truth)
    lo, hi = vc["interval_m_s"]
    assert lo < vc["extrapolated_m_s"] < (math.inf if hi is None else hi)
    assert vc["steps_used"] == [1, 2, 3, 4]
    assert vc["decay_rate"]["v_crit_m_s"] is not None
    assert vc["zimmerman_weissenburger"]["v_crit_m_s"] is not None
    assert vc["run_extrapolated_m_s"] is not None           # the run's last assessment extrapolated too
    assert out["band_hz"] == [0.8, 6.0]                     # the plan's band from the recording


def test_report_files(analyzed):
    out, rep = analyzed
    names = {"modes_vs_speed.png", "spectrogram.png", "whirl_orbits.png", "run_overview.png", "report.md",
             "report.html"}
    assert names <= {p.name for p in rep.iterdir()}
    for n in names:
        if n.endswith(".png"):
            data = (rep / n).read_bytes()
            assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000, n
    md = (rep / "report.md").read_text()
    for n in ("modes_vs_speed.png", "spectrogram.png", "whirl_orbits.png", "run_overview.png"):
        assert f"]({n})" in md
    assert "extrapolated (re-identified" in md and "predicted (rigid-blade, 2000 rpm)" in md
    assert md.count("\n| 1 |") == 1 and "| backward |" in md       # steps numbered from 1, as on the console
    html = (rep / "report.html").read_text()
    assert html.count("<img ") == 4 and "<table>" in html


def test_orbit_sense_agrees_with_whirl_tags(tunnel_run):
    """The orbit figure's sense of motion (from the band-passed signals) against the tags."""
    from whirlrig.rig.recorded import Recording
    from whirlrig.rig.report import _band_angle, orbit_sense

    rec = Recording.open(tunnel_run.path).steps()[0]
    k = slice(200, 200 + 3 * 500)                              # 3 s after the tap
    back = orbit_sense(_band_angle(rec.t_s, rec.yaw, 2.21)[k], _band_angle(rec.t_s, rec.pitch, 2.21)[k])
    fwd = orbit_sense(_band_angle(rec.t_s, rec.yaw, 3.94)[k], _band_angle(rec.t_s, rec.pitch, 3.94)[k])
    # ccw propeller (seen from the front): backward whirl turns clockwise (base/whirl.py)
    assert (back, fwd) == ("clockwise", "counter-clockwise")


def test_unfinished_recording(tunnel_run, analyzed):
    """A recording that was never closed: same results for the finished steps, the step being
    acquired at the crash as an 'unfinished' window."""
    from whirlrig.rig.recording import RecordingReader

    r = RecordingReader(tunnel_run.crashed)
    assert not r.complete
    code, text = cli("analyze", tunnel_run.crashed, "--rigid-blades", "--json")
    assert code == 0
    out = json.loads(text)
    full, _ = analyzed
    assert out["complete"] is False and out["recovery"]["truncated_bytes"] > 0
    steps = out["steps"]
    assert [s["source"] for s in steps] == ["window", "window", "window", "unfinished"]
    for a, b in zip(steps[:3], full["steps"][:3]):
        assert a["v_m_s"] == pytest.approx(b["v_m_s"], abs=1e-9)
        assert a["selected"]["backward"]["damping_ratio"] == pytest.approx(b["selected"]["backward"]["damping_ratio"],
                                                                             rel=1e-9)
    last = steps[3]
    assert last["v_m_s"] == pytest.approx(10.0, abs=0.1)
    assert 9.0 < last["t1_s"] - last["t0_s"] < 12.5         # about the 12 s acquired before the crash
    assert last["selected"]["backward"] is not None
    assert out["v_crit"]["extrapolated_m_s"] is not None
    assert any("not finished" in n for n in out["notes"])


def test_recording_of_whirl_run(tmp_path):
    """End to end: a short campaign with ``whirl run --backend sim --fast --record`` (rigid blades),
    then ``whirl analyze`` on its file: the re-identification reproduces the run's own results."""
    rec = tmp_path / "run.mcap"
    rigid = [f"model.shape_functions.{k}=0" for k in ("in_plane_h", "traction_w", "out_of_plane_v", "torsion_t")]
    sets = rigid + ["plan.ground_test.enabled=false", "sim.truth.pylon_model=as_rig",
                    "plan.tunnel.steps.range.start_m_s=8.0", "plan.tunnel.steps.range.stop_m_s=10.0",
                    "plan.tunnel.steps.range.step_m_s=1.0", "plan.acquisition.dwell_s=20.0",
                    # a 50 ms tick and a 3 s tunnel settle, as the other short runs (tests/rig/conftest.py): the claim
                    # is that analyze reproduces the run's own results on the same windows, whatever their timing
                    "plan.safety.tick_s=0.05", "plan.tunnel.settle_time_s=3"]
    argv = ["run", "demonstrator", "--rig", "flexible_pylon", "--backend", "sim", "--fast", "--seed", "5",
            "--record", rec, "--status-every", "0"]
    for s in sets:
        argv += ["--set", s]
    code, _ = cli(*argv)
    assert code == 0 and rec.exists()
    code, text = cli("analyze", rec, "--json")          # the rig in the recording has rigid blades already
    assert code == 0
    out = json.loads(text)
    assert out["complete"] and out["model"] == "rigid-blade"
    assert [round(s["v_m_s"]) for s in out["steps"]] == [8, 9, 10]
    for s in out["steps"]:
        assert s["run"] is not None
        run_b = next(m for m in s["run"]["modes"] if m["name"] == "backward")
        mine = s["selected"]["backward"]
        assert mine["frequency_hz"] == pytest.approx(run_b["frequency_hz"], rel=1e-3)
        assert mine["damping_ratio"] == pytest.approx(run_b["damping_ratio"], abs=3e-4)
    vc = out["v_crit"]
    assert vc["extrapolated_m_s"] == pytest.approx(vc["run_extrapolated_m_s"], abs=0.3)
    assert abs(vc["extrapolated_m_s"] - vc["predicted_m_s"]) < 1.0


# ---------------------------------------------------------------------------- small synthetic recordings

def synthetic_recording(path, *, v_m_s=9.0, rpm=2000.0, rig_yaml=None, windows=True, seconds=30.0, attachments=None,
                        line=None):
    """A hand-made recording: a 2-mode whirl free decay on pitch/yaw, constant tunnel and rpm; ``line``:
    (frequency [Hz], amplitude relative to the largest sample) of a backward-whirling stationary line added."""
    from whirlrig.analysis.signals import SyntheticMode, free_decay
    from whirlrig.base.bus import PROCEDURE_TOPICS
    from whirlrig.rig.recording import Recorder
    from whirlrig.base.samples import SampleBatch

    sig = free_decay([SyntheticMode(2.2, 0.012, "backward"), SyntheticMode(3.9, 0.035, "forward", 0.6)],
                     duration_s=seconds, taps_s=(1.0,), seed=4)
    t_ns = (np.asarray(sig.t_s) * 1e9).astype(np.int64) + 1_000_000_000
    if line is not None:
        w, a = 2 * np.pi * line[0] * np.asarray(sig.t_s), line[1] * np.abs(sig.signals["pitch"]).max()
        sig.signals["pitch"], sig.signals["yaw"] = sig.signals["pitch"] + a * np.cos(w), sig.signals["yaw"] + a * np.sin(w)
    with Recorder(path) as rec:
        if rig_yaml is not None:
            rec.add_attachment("rig.yaml", rig_yaml)
        for name, text in (attachments or {}).items():
            rec.add_attachment(name, text)
        for k in range(0, t_ns.size, 50):
            sl = slice(k, k + 50)
            rec.write_item(SampleBatch("accel", t_ns[sl], np.stack([sig.signals["pitch"][sl], sig.signals["yaw"][sl]], 1),
                                       np.arange(k, k + t_ns[sl].size), ("pitch_acc_rad_s2", "yaw_acc_rad_s2")))
            rec.write_item(SampleBatch("tunnel", t_ns[sl][:1], np.array([[v_m_s, v_m_s, 50.0, 1.225]]),
                                       np.array([k]), ("speed_m_s", "setpoint_m_s", "dp_Pa", "density_kg_m3")))
            rec.write_item(SampleBatch("tach.rpm", t_ns[sl][:1], np.array([[rpm]]), np.array([k]), ("rotor_speed_rpm",)))
        if windows:
            rec.write_json(PROCEDURE_TOPICS["windows"], int(t_ns[-1]), {"request_id": 1, "step_index": 0,
                                                                       "v_set_m_s": v_m_s, "t0_ns": int(t_ns[0]),
                                                                       "t1_ns": int(t_ns[-1]) + 1})
    return path


def test_no_rig_in_recording_then_rig_option(tmp_path):
    p = synthetic_recording(tmp_path / "bare.mcap")
    code, text = cli("analyze", p, "--json")
    assert code == 0
    out = json.loads(text)
    assert out["v_crit"]["predicted_m_s"] is None
    assert any("no prediction" in n and "--rig" in n for n in out["notes"])
    s = out["steps"][0]
    assert s["selected"]["backward"]["frequency_hz"] == pytest.approx(2.2, rel=2e-3)
    assert s["selected"]["backward"]["damping_ratio"] == pytest.approx(0.012, rel=0.1)
    assert out["v_crit"]["extrapolated_m_s"] is None        # one speed only
    code, text = cli("analyze", p, "--json", "--rig", "flexible_pylon", "--rigid-blades")
    out = json.loads(text)
    assert code == 0 and out["rig"] == "flexible_pylon"
    assert out["steps"][0]["predicted"]["backward"]["frequency_hz"] == pytest.approx(2.19, abs=0.05)


def _rig_texts():
    """The flexible_pylon rig file (prior) and the same rig as a beam with a soft clamp, 40 N.m/rad (updated)."""
    import yaml

    from whirlrig.base.config import load_rig
    from whirlrig.base.schema import plain_data

    d = plain_data(load_rig("flexible_pylon").to_dict())
    prior = yaml.safe_dump(d, sort_keys=False)
    d["pylon"]["model"] = "beam"
    for k in ("stiffness_pitch_Nm_rad", "stiffness_yaw_Nm_rad"):
        d["pylon"].pop(k, None)
    d["pylon"]["clamp_compliance_rad_N_m"] = 1.0 / 40.0
    return prior, "# updated from the campaign's ground test\n" + yaml.safe_dump(d, sort_keys=False)


def test_the_ground_tests_updated_rig_predicts_unless_the_prior_is_asked_for(tmp_path, capsys):
    """A recording whose campaign updated its model (rig.updated.yaml, prediction.updated.json): ``analyze``
    compares the steps with the updated model and says so; ``--model-source prior`` with the rig the run
    started from; both of the run's own predictions are reported (issue 11's 'the operator sees prior and
    updated')."""
    prior, updated = _rig_texts()
    summ = lambda v, upd, iv=None: json.dumps({"rpm": 2000.0, "v_crit_m_s": v, "critical_mode": "backward",   # noqa: E731
                                               "model": "beam" if upd else "torsion_spring", "updated": upd,
                                               "v_crit_interval_m_s": iv, "modes": []})
    p = synthetic_recording(tmp_path / "upd.mcap", rig_yaml=prior, attachments={
        "rig.updated.yaml": updated, "prediction.json": summ(11.93, False),
        "prediction.updated.json": summ(12.04, True, [12.01, 12.07])})
    code, text = cli("analyze", p, "--json", "--rigid-blades")
    out = json.loads(text)
    assert code == 0 and out["rig_source"] == "recording (attachment rig.updated.yaml)"
    vc = out["v_crit"]
    assert vc["prediction_source"] == "updated" and "beam" in out["model"]
    assert vc["run_predicted_prior_m_s"] == 11.93 and vc["run_predicted_updated_m_s"] == 12.04
    assert vc["run_predicted_updated_interval_m_s"] == [12.01, 12.07]
    f_updated = out["steps"][0]["predicted"]["backward"]["frequency_hz"]
    code, text = cli("analyze", p, "--json", "--rigid-blades", "--model-source", "prior")
    out = json.loads(text)
    assert code == 0 and out["v_crit"]["prediction_source"] == "prior"
    assert out["rig_source"] == "recording (attachment rig.yaml)"
    f_prior = out["steps"][0]["predicted"]["backward"]["frequency_hz"]
    assert f_prior == pytest.approx(2.19, abs=0.05) and abs(f_updated / f_prior - 1) > 0.02
    code, text = cli("analyze", p, "--rigid-blades")                    # the table says which, and both
    assert code == 0 and "(updated from the ground test)" in text
    assert "prior V_crit = 11.93 m/s, updated from the ground test 12.04 m/s [12.01, 12.07]" in text
    # no update in the recording: auto predicts with the prior and says so; 'updated' is one line, exit 2
    q = synthetic_recording(tmp_path / "noupd.mcap", rig_yaml=prior)
    code, text = cli("analyze", q, "--json", "--rigid-blades")
    assert code == 0 and json.loads(text)["v_crit"]["prediction_source"] == "prior"
    assert main(["analyze", str(q), "--model-source", "updated", "--rigid-blades"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "rig.updated.yaml" in err and "no ground test updated the model" in err


def test_plateaus_without_windows_and_table_output(tmp_path):
    p = synthetic_recording(tmp_path / "nowin.mcap", windows=False, seconds=40.0)
    code, text = cli("analyze", p, "--no-prediction")
    assert code == 0
    assert "plateau" in text
    row = next(ln for ln in text.splitlines() if "backward" in ln)
    assert float(row.split("|")[1].split()[1]) == pytest.approx(2.2, rel=2e-3)     # f [Hz]
    assert float(row.split("|")[1].split()[3]) == pytest.approx(1.2, rel=0.15)     # zeta [%]


def test_a_steps_warnings_and_sustained_oscillations_are_shown(tmp_path):
    """The identification's warnings (here a stationary backward-whirling line: a limit cycle or an
    external line) reach the offline table under their step, and the JSON."""
    p = synthetic_recording(tmp_path / "line.mcap", line=(2.9, 0.05), seconds=60.0)
    code, text = cli("analyze", p, "--no-prediction")
    assert code == 0
    warned = [ln for ln in text.splitlines() if "| warning: sustained backward-whirl oscillation at 2.90" in ln]
    assert len(warned) == 1, text
    code, out = cli("analyze", p, "--no-prediction", "--json")
    step = json.loads(out)["steps"][0]
    assert [round(o["frequency_hz"], 2) for o in step["oscillations"]] == [2.9]
    assert any(w.startswith("sustained backward-whirl oscillation") for w in step["warnings"])


def test_bad_input_files(tmp_path, capsys):
    assert main(["analyze", str(tmp_path / "missing.mcap")]) == 2
    assert "cannot read" in capsys.readouterr().err
    bad = tmp_path / "not.mcap"
    bad.write_text("time_s,pitch\n0,1\n")
    assert main(["analyze", str(bad)]) == 2
    assert "not an MCAP file" in capsys.readouterr().err
    p = synthetic_recording(tmp_path / "x.mcap")
    assert main(["analyze", str(p), "--band", "5", "1"]) == 2
    assert "--band" in capsys.readouterr().err
