"""Bad beam rig files: one clear line naming the file and key, exit code 2 (issue 11)."""

from pathlib import Path

import pytest

from whirlrig.rig.cli import main

RIG = Path(__file__).resolve().parents[2] / "rig" / "configs" / "flexible_pylon.yaml"


def beam_file(tmp_path, old, new):
    text = RIG.read_text().replace("  model: torsion_spring\n", "  model: beam\n")
    assert old in text
    p = tmp_path / "bad.yaml"
    p.write_text(text.replace(old, new, 1))
    return p


@pytest.mark.parametrize("old,new,key", [
    ("mass_kg: 0.496", "mass_kg: -0.496", "pylon.tip_bodies[0].mass_kg"),
    ("transverse_inertia_kg_m2: 5.1e-4", "transverse_inertia_kg_m2: -5.1e-4", "pylon.tip_bodies[0].transverse_inertia_kg_m2"),
    ("polar_inertia_kg_m2: 1.55e-4", "polar_inertia_kg_m2: -1.55e-4", "pylon.tip_bodies[0].polar_inertia_kg_m2"),
    ("inner_diameter_m: 0.008", "inner_diameter_m: 0.010", "pylon.inner_diameter_m"),
    ("elements: 8 ", "elements: 40 ", "pylon.elements"),
    ("mass_kg: 0.283", "mass_kg: 0.383", "pylon.tip_bodies"),
    ("spin_inertia_kg_m2: 5.0e-5", "spin_inertia_kg_m2: 5.0e-3", "pylon.tip_bodies[0].spin_inertia_kg_m2"),
])
def test_bad_beam_rig(tmp_path, capsys, old, new, key):
    p = beam_file(tmp_path, old, new)
    assert main(["rig", "show", str(p)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert str(p) in err and f"'{key}'" in err


def test_stiffness_override_is_refused_by_the_beam(tmp_path, capsys):
    p = beam_file(tmp_path, "  length_m: 0.135\n", "  length_m: 0.135\n  stiffness_pitch_Nm_rad: 7.0\n")
    assert main(["predict", str(p), "--rigid-blades"]) == 2
    assert "pylon.stiffness_pitch_Nm_rad" in capsys.readouterr().err


def test_both_models_through_the_commands(capsys):
    for model in ("torsion_spring", "beam"):
        assert main(["rig", "show", "flexible_pylon", "--set", f"pylon.model={model}", "--json"]) == 0
        capsys.readouterr()
    assert main(["predict", "flexible_pylon", "--set", "pylon.model=beam", "--rigid-blades", "--json"]) == 0
    assert '"v_crit_m_s": 12.0' in capsys.readouterr().out
