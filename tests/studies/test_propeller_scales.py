"""The propeller scales (chord, twist, polar lift slope and zero-lift angle) against their closed forms."""

import numpy as np
import pytest

from whirlrig.base.config import load_rig
from whirlrig.base.errors import ConfigError
from whirlrig.predictions.geometry import propeller_inertia, rotor_from_rig, unscaled_rotor_from_rig

R_TEST = np.linspace(0.06, 0.19, 7)


@pytest.fixture(scope="module")
def nominal():
    return rotor_from_rig(load_rig("flexible_pylon"))


def rotor(*overrides):
    return rotor_from_rig(load_rig("flexible_pylon", list(overrides)))


def test_no_scale_is_the_unscaled_rotor():
    rig = load_rig("flexible_pylon")
    base = unscaled_rotor_from_rig(rig)
    assert rotor_from_rig(rig, unscaled=base) is base


def test_chord_scale_scales_chord_area_and_blade_inertia(nominal):
    s = rotor("propeller.blade.chord_scale=1.1")
    np.testing.assert_allclose(s.chord(R_TEST), 1.1 * nominal.chord(R_TEST), rtol=1e-12)
    np.testing.assert_allclose(s.area(R_TEST), 1.1 * nominal.area(R_TEST), rtol=1e-12)
    np.testing.assert_allclose(s.thickness(R_TEST), nominal.thickness(R_TEST), rtol=1e-12)
    i0, i1 = propeller_inertia(nominal), propeller_inertia(s)
    assert i1.blade_mass_kg == pytest.approx(1.1 * i0.blade_mass_kg, rel=1e-9)   # S ~ c: blade mass ~ c
    assert i1.hub_mass_kg == i0.hub_mass_kg
    assert s.aspect_ratio == pytest.approx(nominal.aspect_ratio / 1.1, rel=1e-6)  # A = L^2 / S_planform


def test_twist_scale(nominal):
    s = rotor("propeller.blade.twist_scale=1.05", "propeller.blade.pitch_m=0.330")
    np.testing.assert_allclose(s.twist(R_TEST), 1.05 * nominal.twist(R_TEST), rtol=1e-12)


def test_polar_lift_slope_and_zero_lift_shift(nominal):
    s = rotor("propeller.airfoil.lift_slope_scale=0.9", "propeller.airfoil.zero_lift_shift_rad=0.01")
    a, re = np.radians(np.linspace(-4, 8, 13)), np.full(13, 5e4)
    cl0, cd0, cm0 = nominal.airfoil.coefficients(a - 0.01, re)
    cl, cd, cm = s.airfoil.coefficients(a, re)
    np.testing.assert_allclose(cl, 0.9 * cl0, rtol=1e-12)
    np.testing.assert_allclose(cd, cd0, rtol=1e-12)
    np.testing.assert_allclose(cm, cm0, rtol=1e-12)
    np.testing.assert_allclose(s.airfoil.lift_slope(a, re), 0.9 * nominal.airfoil.lift_slope(a - 0.01, re))
    assert s.airfoil.zero_lift_angle(5e4) == pytest.approx(nominal.airfoil.zero_lift_angle(5e4) + 0.01, abs=1e-12)
    lo, hi = nominal.airfoil.alpha_range_rad()
    assert s.airfoil.alpha_range_rad() == pytest.approx((lo + 0.01, hi + 0.01))


def test_scales_have_physical_ranges():
    with pytest.raises(ConfigError, match="chord_scale"):
        load_rig("flexible_pylon", ["propeller.blade.chord_scale=0"])
    with pytest.raises(ConfigError, match="zero_lift_shift_rad"):
        load_rig("flexible_pylon", ["propeller.airfoil.zero_lift_shift_rad=0.5"])
