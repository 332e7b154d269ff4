"""``whirl calibrate`` on a ground test of the simulated rig whose twin differs from the nominal rig.

The rig file is the packaged ``flexible_pylon`` with a ``sim`` truth of stiffness x1.08 and damping
x1.5 (the pylon the analysis does not know). The ground test is recorded here with the simulated
devices and the project's Recorder: tunnel off; rotor still, then 1000, 2000 and 3000 rpm; one tap
and one acquisition window each. The calibration must find the twin's stiffness within a few % and
its damping within ~10 %, and its re-predicted V_crit must move to the twin's.
"""

from __future__ import annotations

import io
import json
from contextlib import redirect_stdout
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from whirlrig.rig.cli import main

STIFFNESS_SCALE = 1.08
DAMPING_SCALE = 1.5
GROUND_STEPS = ((0.0, 0.0), (0.0, 1000.0), (0.0, 2000.0), (0.0, 3000.0))


def ground_test(path, rig, steps=GROUND_STEPS, *, tap=0.004, settle_s=8.0, dwell_s=15.0, seed=7):
    """Record a ground test of the twin like ``whirl run --record`` would (windows, states, rig)."""
    from whirlrig.rig.groundtest import record_ground_test

    return record_ground_test(path, rig, [rpm for _, rpm in steps], tap_N_m_s=tap, settle_s=settle_s,
                              dwell_s=dwell_s, seed=seed)


def twin_rig_file(path: Path, pylon_lines: str | None = None) -> Path:
    """The packaged flexible_pylon.yaml, text-edited: the twin's truth in ``sim`` (comments kept)."""
    from whirlrig.base.config import config_path

    text = config_path("flexible_pylon").read_text()
    text = text.replace("  stiffness_scale: 1.0", f"  stiffness_scale: {STIFFNESS_SCALE}")
    text = text.replace("  damping_scale: 1.0", f"  damping_scale: {DAMPING_SCALE}")
    # the scales apply to the rig file's own (torsion-spring) model, as these tests were written for
    text = text.replace("  truth: {pylon_model: beam}", "  truth: {pylon_model: as_rig}")
    assert f"stiffness_scale: {STIFFNESS_SCALE}" in text and f"damping_scale: {DAMPING_SCALE}" in text
    if "\n  motor:" not in text.split("\nsim:")[1]:
        text = text.replace("\nsim:\n", "\nsim:\n  motor: {torque_scale: 1.0}\n")
    if pylon_lines:
        text = text.replace("  length_m: 0.135\n", "  length_m: 0.135\n" + pylon_lines, 1)
    path.write_text(text)
    return path


def cli(*argv) -> tuple[int, str]:
    out = io.StringIO()
    with redirect_stdout(out):
        code = main([str(a) for a in argv])
    return code, out.getvalue()


def v_crit(rig, rpm=2000.0) -> float:
    from whirlrig.predictions.model import build_model, rpm_to_rad_s
    from whirlrig.predictions.predict import predict

    return predict(build_model(rig, flexible=False), np.arange(7.0, 19.6, 0.5), rpm_to_rad_s(rpm), rpm=rpm).v_crit_m_s


@pytest.fixture(scope="module")
def ground(tmp_path_factory):
    from whirlrig.base.device_schema import SIM_SCHEMA, settings
    from whirlrig.drivers.sim.twin import true_rig
    from whirlrig.base.config import load_rig

    d = tmp_path_factory.mktemp("calibrate")
    rig_file = twin_rig_file(d / "twin_rig.yaml")
    rig = load_rig(rig_file)
    twin = ground_test(d / "ground.mcap", rig)
    truth = true_rig(rig, settings(SIM_SCHEMA, rig.sim))
    return SimpleNamespace(dir=d, rig_file=rig_file, rig=rig, truth=truth, twin=twin, path=d / "ground.mcap")


@pytest.fixture(scope="module")
def calibrated(ground):
    out = ground.dir / "calibrated.yaml"
    code, text = cli("calibrate", ground.path, "--rig", ground.rig_file, "--rigid-blades", "-o", out, "--json",
                     "--report", ground.dir / "report")
    assert code == 0
    return json.loads(text), out


def test_fitted_pylon_matches_the_twin(ground, calibrated):
    from whirlrig.predictions.pylon import pylon_figures

    res, _ = calibrated
    nominal, true = pylon_figures(ground.rig.pylon), pylon_figures(ground.truth.pylon)
    assert true.stiffness_pitch_Nm_rad == pytest.approx(STIFFNESS_SCALE * nominal.stiffness_pitch_Nm_rad)
    assert res["symmetric"] is True                           # round tube: one K, one C
    assert len(res["points"]) == 4 and [round(p["rpm"], -1) for p in res["points"]] == [0, 1000, 2000, 3000]
    fit = res["fitted"]
    for k, t in (("stiffness_pitch_Nm_rad", true.stiffness_pitch_Nm_rad),
                 ("stiffness_yaw_Nm_rad", true.stiffness_yaw_Nm_rad)):
        assert fit[k] == pytest.approx(t, rel=0.02), (k, fit[k], t)
    for k, t in (("damping_pitch_N_m_s_rad", true.damping_pitch_N_m_s_rad),
                 ("damping_yaw_N_m_s_rad", true.damping_yaw_N_m_s_rad)):
        assert fit[k] == pytest.approx(t, rel=0.10), (k, fit[k], t)
    assert res["fit"]["success"]
    # the calibrated model reproduces the measured frequencies; the nominal one is ~4 % low
    for p in res["points"]:
        for m in p["measured"]:
            fa = min(p["calibrated_model"], key=lambda x: abs(x["frequency_hz"] - m["frequency_hz"]))["frequency_hz"]
            fb = min(p["nominal_model"], key=lambda x: abs(x["frequency_hz"] - m["frequency_hz"]))["frequency_hz"]
            assert fa == pytest.approx(m["frequency_hz"], rel=3e-3)
            assert abs(fb / m["frequency_hz"] - 1) > 0.015


def test_v_crit_before_and_after(ground, calibrated):
    res, _ = calibrated
    vc = res["v_crit"]
    assert vc["rpm"] == 2000.0
    assert vc["nominal_m_s"] == pytest.approx(v_crit(ground.rig), abs=0.02)
    truth = v_crit(ground.truth)
    assert truth - vc["nominal_m_s"] > 0.4                    # the stiffer, more damped twin flutters later
    assert vc["calibrated_m_s"] == pytest.approx(truth, abs=0.15), (vc, truth)


def test_calibrated_rig_file(ground, calibrated):
    from whirlrig.predictions.pylon import pylon_figures
    from whirlrig.base.config import load_rig

    res, out = calibrated
    text = out.read_text()
    assert text.startswith("# Calibrated by 'whirl calibrate' from the ground-test recording")
    assert str(ground.path) in text.split("\n\n")[0]
    assert "# Table 4.6" in text and "# Digital twin (drivers/sim)" in text        # the input's comments kept
    assert text.count("# calibrated") == 4
    rig = load_rig(out)
    py = pylon_figures(rig.pylon)
    assert py.stiffness_source == "rig file"
    assert py.stiffness_pitch_Nm_rad == pytest.approx(res["fitted"]["stiffness_pitch_Nm_rad"], rel=1e-5)
    assert py.damping_yaw_N_m_s_rad == pytest.approx(res["fitted"]["damping_yaw_N_m_s_rad"], rel=1e-5)
    # everything else as in the input (the sim truth too)
    a, b = rig.to_dict(), ground.rig.to_dict()
    for k in a:
        if k not in ("pylon", "_source", "_dir"):
            assert a[k] == b[k], k
    assert {k: v for k, v in a["pylon"].items() if "stiffness" not in k and "damping" not in k} == \
        {k: v for k, v in b["pylon"].items() if "stiffness" not in k and "damping" not in k}


def test_report_and_table(ground, calibrated, tmp_path):
    rep = ground.dir / "report"
    png = (rep / "calibration.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    md = (rep / "calibration.md").read_text()
    assert "](calibration.png)" in md and "| stiffness_pitch_Nm_rad |" in md and "calibrated" in md
    # the table output, with --stiffness-only: damping held at nominal, stiffness still found
    code, text = cli("calibrate", ground.path, "--rig", ground.rig_file, "--rigid-blades", "--stiffness-only",
                     "-o", tmp_path / "k_only.yaml")
    assert code == 0
    row = next(ln for ln in text.splitlines() if ln.startswith("pylon.stiffness_pitch_Nm_rad"))
    k = float(row.split("fitted")[1].split()[0])
    from whirlrig.predictions.pylon import pylon_figures

    assert k == pytest.approx(pylon_figures(ground.truth.pylon).stiffness_pitch_Nm_rad, rel=0.03)
    row = next(ln for ln in text.splitlines() if ln.startswith("pylon.damping_pitch_N_m_s_rad"))
    assert "(x1.0000)" in row


def test_calibrated_yaml_text_edits_only_the_pylon():
    from whirlrig.rig.calibration import calibrated_yaml_text
    from whirlrig.base.config import parse_yaml

    src = ("name: x   # a rig\npylon:            # the pylon\n  kind: lumped\n  length_m: 0.1\n"
           "  damping_pitch_N_m_s_rad: 0.01   # old\n  # a comment inside\n  damping_yaw_N_m_s_rad: 0.01\n\n"
           "motor:\n  mass_kg: 0.8\n")
    vals = {"stiffness_pitch_Nm_rad": 6.5, "stiffness_yaw_Nm_rad": 6.25, "damping_pitch_N_m_s_rad": 0.0151,
            "damping_yaw_N_m_s_rad": 0.0149}
    out = calibrated_yaml_text(src, vals, "# header\n")
    assert out.startswith("# header\nname: x   # a rig\n") and "# a comment inside" in out and "# old" not in out
    d = parse_yaml(out)
    assert d["pylon"] == {"kind": "lumped", "length_m": 0.1, **vals}
    assert d["motor"] == {"mass_kg": 0.8}
    with pytest.raises(ValueError):
        calibrated_yaml_text("pylon: {kind: lumped}\n", vals, "")


def test_asymmetric_pylon_separate_fit(tmp_path):
    """Pitch and yaw springs that differ (rig keys): the fit is done for each, and both are found."""
    from whirlrig.base.device_schema import SIM_SCHEMA, settings
    from whirlrig.drivers.sim.twin import true_rig
    from whirlrig.predictions.pylon import pylon_figures
    from whirlrig.base.config import load_rig

    rig_file = twin_rig_file(tmp_path / "asym.yaml", "  stiffness_pitch_Nm_rad: 5.5\n  stiffness_yaw_Nm_rad: 6.5\n")
    rig = load_rig(rig_file)
    ground_test(tmp_path / "g.mcap", rig, ((0.0, 0.0), (0.0, 1500.0), (0.0, 3000.0)), dwell_s=12.0)
    code, text = cli("calibrate", tmp_path / "g.mcap", "--rig", rig_file, "--rigid-blades", "-o",
                     tmp_path / "cal.yaml", "--json")
    assert code == 0
    res = json.loads(text)
    assert res["symmetric"] is False
    true = pylon_figures(true_rig(rig, settings(SIM_SCHEMA, rig.sim)).pylon)
    assert res["fitted"]["stiffness_pitch_Nm_rad"] == pytest.approx(true.stiffness_pitch_Nm_rad, rel=0.03)
    assert res["fitted"]["stiffness_yaw_Nm_rad"] == pytest.approx(true.stiffness_yaw_Nm_rad, rel=0.03)


def test_errors(tmp_path, capsys):
    from whirlrig.base.bus import PROCEDURE_TOPICS
    from whirlrig.rig.recording import Recorder
    from whirlrig.base.samples import SampleBatch

    # a recording with the tunnel running: not a ground test
    p = tmp_path / "wind.mcap"
    t = (np.arange(0, 20.0, 0.002) * 1e9).astype(np.int64)
    x = np.exp(-0.2 * t / 1e9) * np.sin(2 * np.pi * 2.2 * t / 1e9)
    with Recorder(p) as rec:
        rec.write_item(SampleBatch("accel", t, np.stack([x, 0.5 * x], 1), np.arange(t.size),
                                   ("pitch_acc_rad_s2", "yaw_acc_rad_s2")))
        rec.write_item(SampleBatch("tunnel", t[::100], np.tile([9.0, 9.0, 50.0, 1.225], (t[::100].size, 1)),
                                   np.arange(t[::100].size), ("speed_m_s", "setpoint_m_s", "dp_Pa", "density_kg_m3")))
        rec.write_json(PROCEDURE_TOPICS["windows"], int(t[-1]), {"request_id": 1, "step_index": 0, "v_set_m_s": 9.0,
                                                                "t0_ns": int(t[0]), "t1_ns": int(t[-1])})
    assert main(["calibrate", str(p), "--rig", "flexible_pylon", "--rigid-blades", "-o", str(tmp_path / "c.yaml")]) == 2
    err = capsys.readouterr().err
    assert "no ground-test point" in err and "9.00 m/s" in err
    assert not (tmp_path / "c.yaml").exists()
    # missing options are argparse errors
    with pytest.raises(SystemExit):
        main(["calibrate", str(p), "--rig", "flexible_pylon"])


def test_the_beam_family_reports_the_modulus_it_may_fit():
    """Every parameter the beam's update may fit has a nominal value to report against: the tube's modulus,
    fitted only when the data ask for it (predictions/updating.py), made ``whirl calibrate`` fail with a
    KeyError in the calibrated file's header on a 30 % softer tube (found on the twin, fixed)."""
    from whirlrig.base.config import load_rig
    from whirlrig.rig.calibration import _beam_family

    fam = _beam_family(load_rig("flexible_pylon", ["pylon.model=beam"]), [])
    extra = fam.extended["extra"]
    assert set(extra) == {"tube_modulus_scale"} and fam.nominal["tube_modulus_scale"] == 1.0
    assert set(fam.x0) | set(extra) <= set(fam.nominal) and fam.extended["starts"] and fam.extended["priors"]
