"""Pylon figures against the thesis (Tables 4.6, 4.8, 4.9; eq. 4.6-4.10) to 0.5 %."""

import math
from pathlib import Path

import pytest
import yaml

from whirlrig.predictions.pylon import cantilever_tip_mass_frequency_hz, pylon_figures, static_tip
from whirlrig.base.config import load_rig

# the thesis figures, vendored with their provenance (tests/data/README.md)
REF = Path(__file__).resolve().parents[1] / "data" / "thesis_values.yaml"


@pytest.fixture(scope="module")
def thesis():
    return yaml.safe_load(REF.read_text(encoding="utf-8"))


def rel(a, b):
    return abs(a - b) / abs(b)


def test_flexible_pylon_figures(thesis):
    t = thesis["flexible_pylon"]
    py = pylon_figures(load_rig("flexible_pylon").pylon)
    assert rel(py.mass_kg, t["mass_kg"]) < 5e-3
    assert rel(py.polar_inertia_kg_m2, t["polar_inertia_J1p_kg_m2"]) < 5e-3
    assert rel(py.transverse_inertia_kg_m2, t["transverse_inertia_J2p_kg_m2"]) < 5e-3
    assert rel(py.area_moment_m4, t["area_moment_m4"]) < 5e-3
    assert rel(py.stiffness_pitch_Nm_rad, t["stiffness_pitch_yaw_Nm_rad"]) < 5e-3
    assert py.stiffness_pitch_Nm_rad == py.stiffness_yaw_Nm_rad
    # static tip with the thesis's tip load: F = (m_motor + m_prop) g, M0 = m_prop g L_motor (eq. 4.4)
    EI = py.young_Pa * py.area_moment_m4
    d, th = static_tip(EI, py.length_m, (0.8 + 0.12) * 9.81, 0.12 * 9.81 * 0.090)
    assert rel(d, t["static_tip_deflection_m"]) < 5e-3
    assert rel(math.degrees(th), t["static_tip_rotation_deg"]) < 5e-3
    f = cantilever_tip_mass_frequency_hz(EI, py.length_m, 0.92, py.mass_kg)
    assert rel(f, t["uncoupled_pitch_yaw_frequency_hz"]) < 5e-3


def test_rigid_pylon_figures(thesis):
    t = thesis["rigid_pylon_springs"]
    py = pylon_figures(load_rig("rigid_pylon_springs").pylon)
    assert rel(py.mass_kg, t["mass_kg"]) < 5e-3
    assert rel(py.polar_inertia_kg_m2, t["polar_inertia_J1p_kg_m2"]) < 5e-3
    assert rel(py.transverse_inertia_kg_m2, t["transverse_inertia_J2p_kg_m2"]) < 5e-3
    assert rel(py.bending_stiffness_Nm_rad, t["pylon_alone_stiffness_Nm_rad"]) < 5e-3
    EI = py.young_Pa * py.area_moment_m4
    d, th = static_tip(EI, py.length_m, (0.8 + 0.12) * 9.81, 0.12 * 9.81 * 0.090)
    assert rel(d, t["static_tip"]["deflection_m"]) < 5e-3
    assert rel(math.degrees(th), t["static_tip"]["rotation_deg"]) < 1e-2   # printed to 3 digits


def test_spring_stiffness_geometry(thesis):
    t = thesis["rigid_pylon_springs"]
    # our reading (springs at mid-pylon): K = 2 k (L/2)^2
    py = pylon_figures(load_rig("rigid_pylon_springs").pylon)
    assert py.stiffness_pitch_Nm_rad == pytest.approx(2 * 500 * (0.135 / 2) ** 2)
    # the thesis's printed number is the springs-at-the-tip value
    tip = pylon_figures(load_rig("rigid_pylon_springs", ["pylon.spring_position_fraction=1.0"]).pylon)
    assert rel(tip.stiffness_pitch_Nm_rad, t["example_equivalent_K_Nm_rad"]) < 5e-3


def test_stiffness_override():
    py = pylon_figures(load_rig("flexible_pylon", ["pylon.stiffness_pitch_Nm_rad=3.0"]).pylon)
    assert py.stiffness_pitch_Nm_rad == 3.0 and py.stiffness_source == "rig file"
    assert py.stiffness_yaw_Nm_rad == pytest.approx(6.011, rel=1e-3)
