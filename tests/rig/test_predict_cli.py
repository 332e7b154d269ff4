"""`whirl predict` and `whirl sweep` from the command line (rigid-blade model: the foundation issue)."""

import json

import numpy as np
import pytest

from whirlrig.rig.cli import main


def run_json(capsys, argv):
    code = main(argv)
    out = capsys.readouterr().out
    assert code == 0
    return json.loads(out)


def test_predict_rigid_json_has_both_whirl_modes(capsys):
    d = run_json(capsys, ["predict", "flexible_pylon", "--rigid-blades", "--v-step", "0.5", "--json"])
    assert d["model"] == "rigid-blade"
    names = [m["name"] for m in d["modes"]]
    assert names == ["backward", "forward"]
    b, f = d["modes"]
    assert b["v_m_s"][0] == pytest.approx(7.0) and b["v_m_s"][-1] == pytest.approx(13.0)
    for key in ("frequency_hz", "damping_ratio", "real_part_1_s", "phase_deg", "amplitude_ratio"):
        assert len(b[key]) == len(b["v_m_s"]) == 13
    # whirl nature: circular, opposite directions (thesis convention)
    assert np.allclose(b["phase_deg"], 90, atol=1) and np.allclose(f["phase_deg"], -90, atol=1)
    assert np.allclose(b["amplitude_ratio"], 0.5, atol=1e-3)
    assert max(b["frequency_hz"]) < min(f["frequency_hz"])
    # the backward mode crosses zero damping inside 7-13 m/s, found by root finding (not a grid point)
    assert d["critical_mode"] == "backward"
    vc = d["v_crit_m_s"]
    assert 10.0 < vc < 13.0
    assert min(abs(vc - v) for v in b["v_m_s"]) > 1e-6
    i = int(np.searchsorted(b["v_m_s"], vc))
    assert b["real_part_1_s"][i - 1] < 0 <= b["real_part_1_s"][i]
    # forward stays stable and aerodynamic work has the expected signs
    assert max(f["real_part_1_s"]) < 0 and max(f["aero_work_J"]) < 0
    assert b["aero_work_J"][-1] > 0


def test_predict_no_aero_is_stable_and_speed_independent(capsys):
    d = run_json(capsys, ["predict", "flexible_pylon", "--rigid-blades", "--no-aero", "--v-step", "3", "--json"])
    b, f = d["modes"]
    assert d["v_crit_m_s"] is None
    assert np.ptp(b["frequency_hz"]) < 1e-12 and max(b["real_part_1_s"]) < 0


def test_predict_table_and_plots(capsys, tmp_path):
    assert main(["predict", "flexible_pylon", "--rigid-blades", "--v-step", "1", "--plot", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "V_crit" in out and "backward" in out
    pngs = sorted(p.name for p in tmp_path.glob("*.png"))
    assert pngs == ["aero_work_and_power.png", "phase_and_amplitude_ratio.png", "pylon_tip_orbits.png",
                    "root_locus.png", "whirl_modes_vs_airspeed.png"]
    assert all((tmp_path / p).stat().st_size > 10_000 for p in pngs)


def test_predict_set_override_changes_result(capsys):
    stiff = run_json(capsys, ["predict", "flexible_pylon", "--rigid-blades", "--v-step", "1", "--json",
                              "--set", "pylon.length_m=0.06"])
    assert stiff["v_crit_m_s"] is None          # short pylon: stable over 7-13 m/s (Fig. 4.13 trend)
    assert max(stiff["modes"][0]["real_part_1_s"]) < 0


def test_predict_bad_range_is_a_clear_error(capsys):
    assert main(["predict", "flexible_pylon", "--rigid-blades", "--v-min", "10", "--v-max", "8"]) == 2
    assert "v-min" in capsys.readouterr().err


def test_sweep_pylon_length(capsys):
    d = run_json(capsys, ["sweep", "flexible_pylon", "--rigid-blades", "--param", "pylon.length_m=0.06:0.14:0.04",
                          "--v-step", "0.5", "--json", "--jobs", "2"])
    assert d["param"] == "pylon.length_m"
    assert d["values"] == pytest.approx([0.06, 0.10, 0.14])
    assert d["v_crit_m_s"][0] is None                       # short pylon stable
    assert d["v_crit_m_s"][2] is not None and d["critical_mode"][2] == "backward"


def test_sweep_bad_param(capsys):
    assert main(["sweep", "flexible_pylon", "--param", "pylon.length_m=0.05:0.14"]) == 2
    assert "KEY=LO:HI:STEP" in capsys.readouterr().err
