"""`whirl rig show CONFIG --json` reproduces the thesis's derived figures to 0.5 % (issue 2)."""

import json
from pathlib import Path

import pytest
import yaml

from whirlrig.rig.cli import main

# the thesis figures, vendored with their provenance (tests/data/README.md)
REF = Path(__file__).resolve().parents[1] / "data" / "thesis_values.yaml"


@pytest.fixture(scope="module")
def thesis():
    return yaml.safe_load(REF.read_text(encoding="utf-8"))


def show(capsys, name, *extra):
    assert main(["rig", "show", name, "--json", *extra]) == 0
    return json.loads(capsys.readouterr().out)["derived"]


def close(ours, theirs, rel=5e-3):
    return abs(ours - theirs) <= rel * abs(theirs)


def test_flexible_pylon_derived_figures(capsys, thesis):
    d = show(capsys, "flexible_pylon")
    t, p = thesis["flexible_pylon"], thesis["propeller_apc_15_75x13_3"]
    pairs = [
        (d["pylon_mass_kg"], t["mass_kg"]),
        (d["pylon_polar_inertia_J1p_kg_m2"], t["polar_inertia_J1p_kg_m2"]),
        (d["pylon_transverse_inertia_J2p_kg_m2"], t["transverse_inertia_J2p_kg_m2"]),
        (d["pylon_area_moment_m4"], t["area_moment_m4"]),
        (d["stiffness_pitch_Nm_rad"], t["stiffness_pitch_yaw_Nm_rad"]),
        (d["static_tip_deflection_m"], t["static_tip_deflection_m"]),
        (d["static_tip_rotation_deg"], t["static_tip_rotation_deg"]),
        (d["inertia_ratio_J1_over_J2p"], t["inertia_ratio_J1_over_J2p"]),
        (d["cantilever_tip_mass_frequency_hz"], t["uncoupled_pitch_yaw_frequency_hz"]),
        (d["propeller_mass_kg"], p["mass_kg"]),
        (d["propeller_J1_kg_m2"], p["polar_inertia_J1_kg_m2"]),
        (d["propeller_J2_kg_m2"], p["transverse_inertia_J2_kg_m2"]),
    ]
    bad = [(o, e) for o, e in pairs if not close(o, e)]
    assert not bad


def test_rigid_pylon_derived_figures(capsys, thesis):
    d = show(capsys, "rigid_pylon_springs")
    t = thesis["rigid_pylon_springs"]
    assert close(d["pylon_mass_kg"], t["mass_kg"])
    assert close(d["pylon_transverse_inertia_J2p_kg_m2"], t["transverse_inertia_J2p_kg_m2"])
    assert close(d["pylon_polar_inertia_J1p_kg_m2"], t["polar_inertia_J1p_kg_m2"])
    assert close(d["pylon_bending_stiffness_EI_over_L_Nm_rad"], t["pylon_alone_stiffness_Nm_rad"])
    assert close(d["inertia_ratio_J1_over_J2p"], t["inertia_ratio_J1_over_J2p"])
    assert close(d["static_tip_deflection_m"], t["static_tip"]["deflection_m"])
    # spring <-> rotational stiffness, K = 2 k d^2 (d = L/2 as the rig file says)
    assert d["stiffness_pitch_Nm_rad"] == pytest.approx(2 * d["spring_pitch_N_m"] * d["spring_distance_m"] ** 2)


def test_override_changes_derived_figures(capsys):
    base = show(capsys, "flexible_pylon")
    short = show(capsys, "flexible_pylon", "--set", "pylon.length_m=0.12")
    assert short["stiffness_pitch_Nm_rad"] == pytest.approx(base["stiffness_pitch_Nm_rad"] * 0.135 / 0.12)
    assert short["static_tip_deflection_m"] < base["static_tip_deflection_m"]


def test_table_output(capsys):
    assert main(["rig", "show", "flexible_pylon"]) == 0
    out = capsys.readouterr().out
    assert "static tip deflection" in out and "10.311" in out and "880.01" in out
