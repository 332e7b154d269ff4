"""Propeller geometry: the reconstructed APC 15.75x13-3 blade, section products,
inertia (eq. 3.50-3.54) against Tables 4.3-4.4, and the uniform-beam rotor."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from _scripts import load_script
from whirlrig.predictions.geometry import (
    airfoil_section_factors, blade_sections, finite_blade_correction, gauss_stations, hub_inertia,
    load_blade_table, propeller_inertia, rotor_from_rig)
from whirlrig.base.config import load_rig
from whirlrig.base.errors import ConfigError

REPO = Path(__file__).resolve().parents[2]
DATA = REPO / "predictions" / "data"


@pytest.fixture(scope="module")
def rotor():
    return rotor_from_rig(load_rig("flexible_pylon"))


@pytest.fixture(scope="module")
def gaudemaris():
    return rotor_from_rig(load_rig("gaudemaris_test_case"))


def test_gauss_stations_integrate_polynomials_exactly():
    r, w = gauss_stations(0.02, 0.2, 8)
    assert np.all(np.diff(r) > 0) and r[0] > 0.02 and r[-1] < 0.2
    for k in range(16):
        assert np.sum(w * r**k) == pytest.approx((0.2 ** (k + 1) - 0.02 ** (k + 1)) / (k + 1), rel=1e-12)
    with pytest.raises(ValueError):
        gauss_stations(0.2, 0.1, 8)


def test_hub_ring_inertia_closed_form():
    m, j1, j2 = hub_inertia(0.00787, 0.01905, 0.01625, 1700.0)
    ro, ri, h = 0.01905, 0.003935, 0.01625
    assert m == pytest.approx(1700 * math.pi * (ro**2 - ri**2) * h, rel=1e-12)   # 30.15 g
    assert m == pytest.approx(0.03015, rel=1e-3)
    assert j1 == pytest.approx(m * (ro**2 + ri**2) / 2, rel=1e-12)
    assert j2 == pytest.approx(m * (3 * (ro**2 + ri**2) + h**2) / 12, rel=1e-12)
    assert hub_inertia(0.0, 0.0, 0.0, 0.0) == (0.0, 0.0, 0.0)


def test_clark_y_section_figures_from_coordinates():
    f = airfoil_section_factors(np.loadtxt(DATA / "clarky_coordinates.txt", comments="#"))
    assert f["t_over_c"] == pytest.approx(0.117, abs=0.001)          # Clark-Y 11.7 %
    assert f["area_factor"] == pytest.approx(0.691, abs=0.002)       # S = 0.69 c t
    assert math.degrees(f["flat_bottom_angle_rad"]) == pytest.approx(2.106, abs=0.01)
    assert f["flat_bottom_x"][0] < 0.35 and f["flat_bottom_x"][1] == pytest.approx(1.0)


def test_table_twist_is_pitch_helix_plus_flat_bottom_angle():
    t = load_blade_table(DATA / "apc_15_75x13_3_geometry.csv")
    assert t.pitch_m == pytest.approx(0.330)
    assert t.r_m[0] == pytest.approx(0.01905) and t.r_m[-1] == pytest.approx(0.200)
    delta = airfoil_section_factors(np.loadtxt(DATA / "clarky_coordinates.txt", comments="#"))["flat_bottom_angle_rad"]
    expect = np.arctan(0.330 / (2 * np.pi * t.r_m)) + delta
    assert np.max(np.abs(t.twist_rad - expect)) < math.radians(1e-3)
    # thick near the root, Clark-Y 11.7 % at the tip, monotone
    tc = t.thickness_m / t.chord_m
    assert 0.2 < tc[0] < 0.4 and tc[-1] == pytest.approx(0.117, abs=0.001) and np.all(np.diff(tc) <= 1e-9)
    # real airfoil area
    assert np.allclose(t.area_m2, 0.6913 * t.chord_m * t.thickness_m, rtol=2e-3)


def test_propeller_mass_and_inertia_match_tables_4_3_and_4_4(rotor):
    p = propeller_inertia(rotor)
    assert p.mass_kg == pytest.approx(0.120, rel=0.005)               # Table 4.3
    assert p.mass_kg / 1700.0 == pytest.approx(7.0e-5, rel=0.01)      # volume 7e-5 m3
    assert p.J1_kg_m2 == pytest.approx(880.01e-6, rel=0.005)          # Table 4.4
    assert p.J2_kg_m2 == pytest.approx(446.32e-6, rel=0.005)
    assert p.hub_mass_kg == pytest.approx(0.03015, rel=1e-3)
    assert p.mass_kg == pytest.approx(p.blade_mass_kg + p.hub_mass_kg)
    # eq. 3.50 - 3.51 structure: J2 = J1_blades / 2 + N/2 int rho I_y + J2_hub
    r, w = gauss_stations(rotor.r_root_m, rotor.radius_m, 200)
    iy = np.sum(w * blade_sections(rotor, r).polar_inertia_per_length_kg_m)
    assert p.J2_kg_m2 == pytest.approx((p.J1_kg_m2 - p.J1_hub) / 2 + 1.5 * iy + p.J2_hub, rel=1e-10)


def test_aspect_ratio_gives_the_thesis_c3d(rotor):
    # eq. A.6 on the reconstructed planform reproduces the thesis's C_3D = 0.77 (Section 4.1.2)
    assert float(finite_blade_correction(rotor.aspect_ratio, 0.09)) == pytest.approx(0.77, abs=0.006)
    assert rotor.c3d == pytest.approx(0.77)


def test_section_products_follow_eq_3_53_3_54(rotor):
    r = np.linspace(rotor.r_root_m, rotor.radius_m, 11)
    s = blade_sections(rotor, r)
    c, t = s.chord_m, s.thickness_m
    E, G, rho = 19.3e9, 7.2e9, 1700.0
    assert np.allclose(s.EIx_N_m2, E * c * t**3 / 12)
    assert np.allclose(s.EIz_N_m2, E * c**3 * t / 12)
    assert np.allclose(s.GIy_N_m2, G * (c * t**3 + c**3 * t) / 12)
    assert np.allclose(s.polar_inertia_per_length_kg_m, rho * (c * t**3 + c**3 * t) / 12)
    area = rotor.area(r)
    assert np.allclose(s.mass_per_length_kg_m, rho * area) and np.allclose(s.EA_N, E * area)
    assert np.all(area < c * t)                                       # the real section, not the rectangle
    assert s.r_root_m == rotor.r_root_m and s.r_tip_m == rotor.radius_m
    with pytest.raises(ValueError, match="on the blade"):
        blade_sections(rotor, [0.01])


def test_pitch_override_shifts_twist_as_a_helix():
    base = rotor_from_rig(load_rig("flexible_pylon"))
    new = rotor_from_rig(load_rig("flexible_pylon", ["propeller.blade.pitch_m=0.35"]))
    r = np.array([0.05, 0.1, 0.15])
    expect = base.twist(r) + np.arctan(0.35 / (2 * np.pi * r)) - np.arctan(0.33 / (2 * np.pi * r))
    assert np.allclose(new.twist(r), expect)


def test_uniform_beam_rotor_table_3_1(gaudemaris):
    g = gaudemaris
    assert g.blade_kind == "uniform_beam" and g.twist_mode == "free_stream" and g.n_blades == 4
    r = np.linspace(0.1, 1.2, 5)
    s = blade_sections(g, r)
    assert np.all(s.chord_m == 0.15) and np.all(s.thickness_m == 0) and np.all(np.isnan(s.twist_rad))
    assert np.all(s.mass_per_length_kg_m == 1.0715) and np.all(s.EIx_N_m2 == 8000)
    assert np.all(s.EIz_N_m2 == 12000) and np.all(s.EA_N == 1.5e8) and np.all(s.GIy_N_m2 == 800)
    assert np.allclose(g.twist_at(r, 150.0, 157.0), np.arctan(150.0 / (157.0 * r)))
    p = propeller_inertia(g)
    assert p.hub_mass_kg == 0.0
    assert p.J1_kg_m2 == pytest.approx(4 * 1.0715 * 1.2**3 / 3, rel=1e-10)
    assert p.J2_kg_m2 == pytest.approx(p.J1_kg_m2 / 2 + 2 * 8.407e-4 * 1.2, rel=1e-10)


def test_bad_geometry_input_names_file_and_key(tmp_path):
    with pytest.raises(ConfigError) as e:
        rotor_from_rig(load_rig("flexible_pylon", ["propeller.blade.geometry_file=nowhere.csv"]))
    assert "propeller.blade.geometry_file" in str(e.value) and "nowhere.csv" in str(e.value)
    f = tmp_path / "g.csv"
    f.write_text("r_m,chord_m,thickness_m\n0.02,0.02,0.002\n")
    with pytest.raises(ConfigError, match="twist_deg"):
        load_blade_table(f)
    f.write_text("r_m,chord_m,thickness_m,twist_deg\n0.02,0.02,0.002,40\n0.01,0.02,0.002,30\n")
    with pytest.raises(ConfigError, match="increasing"):
        load_blade_table(f)
    f.write_text("r_m,chord_m,thickness_m,twist_deg\n0.02,-0.02,0.002,40\n0.2,0.02,0.002,30\n")
    with pytest.raises(ConfigError, match="line 2, column 'chord_m'"):
        load_blade_table(f)
    # a rig whose radius overruns the table
    with pytest.raises(ConfigError, match="radius"):
        rotor_from_rig(load_rig("flexible_pylon", ["propeller.radius_m=0.25"]))


def test_geometry_table_relative_to_rig_file(tmp_path):
    """A data file next to the rig file wins over the packaged one; without area_m2, S = c t."""
    text = (REPO / "rig" / "configs" / "flexible_pylon.yaml").read_text()
    (tmp_path / "rig.yaml").write_text(text.replace("apc_15_75x13_3_geometry.csv", "my_blade.csv"))
    t = load_blade_table(DATA / "apc_15_75x13_3_geometry.csv")
    rows = ["r_m,chord_m,thickness_m,twist_deg"] + [f"{a},{b},{c},{math.degrees(d)}" for a, b, c, d in
                                                    zip(t.r_m, t.chord_m, t.thickness_m, t.twist_rad)]
    (tmp_path / "my_blade.csv").write_text("\n".join(rows) + "\n")
    rot = rotor_from_rig(load_rig(tmp_path / "rig.yaml"))
    r = np.array([0.05, 0.1])
    assert np.allclose(rot.area(r), rot.chord(r) * rot.thickness(r))
    assert any("area_m2" in n for n in rot.notes) and any("pitch_m" in n for n in rot.notes)


def test_generator_reproduces_stored_geometry():
    mod = load_script(DATA / "make_geometry.py")
    r, c, t, tw, S, meta = mod.build()
    stored = load_blade_table(DATA / "apc_15_75x13_3_geometry.csv")
    assert np.allclose(stored.r_m, r, atol=1e-5)
    assert np.allclose(stored.chord_m, c, rtol=1e-4) and np.allclose(stored.thickness_m, t, rtol=1e-3)
    assert np.allclose(np.degrees(stored.twist_rad), tw, atol=1e-3)
    m, j1, j2 = meta["fig"]
    assert m == pytest.approx(0.120, rel=1e-6) and j1 == pytest.approx(880.01e-6, rel=1e-6)
