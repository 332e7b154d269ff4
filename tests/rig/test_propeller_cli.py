"""``whirl propeller``: table, JSON, plots and errors, through the CLI entry point."""

from __future__ import annotations

import json

import numpy as np
import pytest

from whirlrig.rig.cli import main


def _json(capsys, *argv):
    assert main(["propeller", *argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_json_at_2000_rpm_uses_apc_speeds_and_compares(capsys):
    d = _json(capsys, "flexible_pylon")
    assert d["rpm"] == 2000
    for k in ("v_m_s", "thrust_N", "torque_Nm", "power_W"):
        assert len(d[k]) == 30
    assert d["v_m_s"][0] == 0.0 and d["v_m_s"][-1] == pytest.approx(13.35)
    assert np.allclose(d["power_W"], np.array(d["torque_Nm"]) * 2000 * 2 * np.pi / 60)
    assert all(d["converged"])
    apc = d["apc"]
    assert apc is not None and apc["thrust_N"][0] == pytest.approx(5.966)
    T, Ta = np.array(d["thrust_N"][:24]), np.array(apc["thrust_at_v_N"][:24])   # V <= 10.59 m/s
    assert np.max(np.abs(T / Ta - 1)) < 0.15
    assert abs(d["zero_thrust_v_m_s"] - 13.35) < 1.0
    assert apc["zero_thrust_v_m_s"] == pytest.approx(13.35)


def test_json_custom_range_rpm_and_set(capsys):
    d = _json(capsys, "flexible_pylon", "--rpm", "3000", "--v-min", "2", "--v-max", "10", "--v-step", "4")
    assert d["rpm"] == 3000 and d["v_m_s"] == [2.0, 6.0, 10.0] and d["apc"] is None
    base = d["thrust_N"][0]
    d2 = _json(capsys, "flexible_pylon", "--rpm", "3000", "--v-min", "2", "--v-max", "10", "--v-step", "4",
               "--set", "air.density_kg_m3=1.0")
    assert d2["thrust_N"][0] == pytest.approx(base / 1.225, rel=0.02)        # thrust scales with density


def test_table_output_names_the_comparison(capsys):
    assert main(["propeller", "flexible_pylon", "--v-min", "0", "--v-max", "15", "--v-step", "3"]) == 0
    out = capsys.readouterr().out
    assert "2000 rpm" in out and "APC thrust" in out and "dT %" in out
    assert "zero thrust (windmilling)" in out and "Table D.2" in out
    lines = [ln for ln in out.splitlines() if ln.strip()[:1].isdigit()]
    assert len(lines) == 6


def test_plots_are_written(tmp_path, capsys):
    assert main(["propeller", "flexible_pylon", "--rpm", "1000", "--v-step", "1", "--plot", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    pngs = sorted(p.name for p in tmp_path.glob("*.png"))
    assert pngs == ["propeller_spanwise_inflow.png", "propeller_thrust_torque.png"]
    assert all((tmp_path / p).stat().st_size > 10_000 for p in pngs)
    assert "Table D.1" in out


@pytest.mark.parametrize("argv, words", [
    (["--rpm", "0"], "rotor speed"),
    (["--v-step", "-1"], "v_step"),
    (["--v-min", "5", "--v-max", "2"], "v_max"),
    (["--set", "propeller.airfoil.polar_file=missing.csv"], "polar_file"),
])
def test_bad_input_is_a_clear_error(capsys, argv, words):
    assert main(["propeller", "flexible_pylon", *argv]) == 2
    err = capsys.readouterr().err
    assert "whirl propeller: error" in err and words in err and "Traceback" not in err


def test_help_speaks_test_engineer(capsys):
    with pytest.raises(SystemExit):
        main(["propeller", "--help"])
    out = capsys.readouterr().out
    assert "windmilling" in out and "--plot" in out and "APC" in out
