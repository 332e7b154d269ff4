"""Airfoil polars: the stored Clark-Y tables, the lookup, the linear model, and the
comparison with the thesis's XFOIL source at Re 50 000."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from whirlrig.predictions.polars import LinearAirfoil, Polar, load_polar, polar_from_arrays
from whirlrig.base.errors import ConfigError

REPO = Path(__file__).resolve().parents[2]
DATA = REPO / "predictions" / "data"
XFOIL_50K = REPO / "tests" / "data" / "clarky_xfoil_re50000.txt"     # vendored (tests/data/README.md)


@pytest.fixture(scope="module")
def polar():
    return load_polar(DATA / "clarky_polars.csv")


@pytest.fixture(scope="module")
def polar9():
    return load_polar(DATA / "clarky_polars_ncrit9.csv")


def _slope_0_5(alpha_deg, cl):
    m = (alpha_deg >= 0) & (alpha_deg <= 5)
    return float(np.polyfit(np.radians(alpha_deg[m]), cl[m], 1)[0])


def _cd_at_cl(cl, cd, target, alpha_deg):
    m = (alpha_deg > -1.5) & (alpha_deg < 6)          # attached, rising branch
    return float(np.interp(target, cl[m], cd[m]))


def test_stored_tables_cover_the_demonstrator(polar, polar9):
    for p in (polar, polar9):
        assert p.re[0] <= 2e4 and p.re[-1] >= 3e5          # 2000 rpm sees 7e3-6.5e4, 6000 rpm ~2e5
        assert math.degrees(p.alpha_rad[0]) == pytest.approx(-10.0)
        assert math.degrees(p.alpha_rad[-1]) == pytest.approx(16.0)
        assert np.all(p.cd > 0)
        # Clark-Y at Re >= 3e5 behaves like the classic airfoil: zero lift near -3.6 deg from the chord line
        assert math.degrees(float(p.zero_lift_angle(3e5))) == pytest.approx(-3.6, abs=0.4)
        assert float(p.lift_slope(math.radians(2.0), 3e5)) == pytest.approx(2 * math.pi * 0.9, rel=0.15)


def test_lookup_is_bilinear_exact_at_nodes_and_vectorised(polar):
    k, j = 4, 50
    cl, cd, cm = polar.coefficients(polar.alpha_rad[j], polar.re[k])
    assert cl == pytest.approx(polar.cl[k, j]) and cd == pytest.approx(polar.cd[k, j]) and cm == pytest.approx(polar.cm[k, j])
    # midway in log(Re) and alpha: the mean of the four corners
    a = 0.5 * (polar.alpha_rad[j] + polar.alpha_rad[j + 1])
    re = math.sqrt(polar.re[k] * polar.re[k + 1])
    cl_mid = polar.coefficients(a, re)[0]
    assert cl_mid == pytest.approx(polar.cl[k:k + 2, j:j + 2].mean(), rel=1e-12)
    alphas = np.radians(np.linspace(-5, 10, 7))
    out = polar.coefficients(alphas[:, None], np.array([3e4, 6e4, 1.2e5])[None, :])
    assert all(o.shape == (7, 3) for o in out)


def test_clamping_is_reported(polar):
    assert polar.re_clamped(np.array([5e3, 5e4, 1e6])).tolist() == [True, False, True]
    assert polar.alpha_clamped(np.radians([-20.0, 0.0, 30.0])).tolist() == [True, False, True]
    lo = polar.coefficients(math.radians(3.0), 1.0e3)
    edge = polar.coefficients(math.radians(3.0), polar.re[0])
    assert lo[0] == pytest.approx(edge[0])


def test_linear_polar_slope_and_zero_lift_are_recovered():
    alpha = np.arange(-10.0, 16.01, 0.25)
    res, ad, cl, cd, cm = [], [], [], [], []
    for re in (2e4, 1e5):
        a0 = -2.0 if re > 5e4 else -1.0
        res += [re] * len(alpha)
        ad += list(alpha)
        cl += list(5.5 * np.radians(alpha - a0))
        cd += [0.02] * len(alpha)
        cm += [-0.05] * len(alpha)
    p = polar_from_arrays(res, ad, cl, cd, cm)
    assert np.allclose(p.lift_slope(np.radians([-5, 0, 10]), 5e4), 5.5, rtol=1e-9)
    assert math.degrees(float(p.zero_lift_angle(2e4))) == pytest.approx(-1.0, abs=1e-9)
    assert math.degrees(float(p.zero_lift_angle(1e5))) == pytest.approx(-2.0, abs=1e-9)
    # halfway in log(Re)
    assert math.degrees(float(p.zero_lift_angle(math.sqrt(2e4 * 1e5)))) == pytest.approx(-1.5, abs=1e-9)


def test_linear_airfoil_interface():
    af = LinearAirfoil(6.2832, math.radians(-2.0), 0.01, -0.03)
    cl, cd, cm = af.coefficients(np.radians([0.0, 2.0]), np.array([1e5, 1e5]))
    assert cl == pytest.approx(6.2832 * np.radians([2.0, 4.0]))
    assert np.all(cd == 0.01) and np.all(cm == -0.03)
    assert np.all(af.lift_slope(np.zeros(3), 1e5) == 6.2832)
    assert float(af.zero_lift_angle(1e5)) == pytest.approx(math.radians(-2.0))


def test_bad_polar_files_name_file_and_column(tmp_path):
    f = tmp_path / "p.csv"
    f.write_text("# test\nre,alpha_deg,cl,cm\n1e5,0,0.3,-0.05\n")
    with pytest.raises(ConfigError) as e:
        load_polar(f)
    assert "p.csv" in str(e.value) and "'cd'" in str(e.value)
    f.write_text("re,alpha_deg,cl,cd,cm\n1e5,0,0.3,0.02,-0.05\n1e5,1,oops,0.02,-0.05\n")
    with pytest.raises(ConfigError) as e:
        load_polar(f)
    assert "line 3" in str(e.value) and "'cl'" in str(e.value) and "oops" in str(e.value)
    f.write_text("re,alpha_deg,cl,cd,cm\n1e5,0,0.3,-0.02,-0.05\n1e5,1,0.4,0.02,-0.05\n")
    with pytest.raises(ConfigError, match="drag coefficient"):
        load_polar(f)
    with pytest.raises(ConfigError, match="readable"):
        load_polar(tmp_path / "missing.csv")


def test_polar_class_rejects_inconsistent_tables():
    with pytest.raises(ValueError):
        Polar(np.array([1e5, 2e5]), np.radians([0.0, 1.0]), np.zeros((2, 3)), np.zeros((2, 2)), np.zeros((2, 2)))


def _xfoil_reference():
    return np.loadtxt(XFOIL_50K, comments="#", skiprows=9)


def test_neuralfoil_polar_matches_thesis_xfoil_at_re_50000(polar9, polar):
    """Same method settings (n_crit 9) as Airfoil Tools' XFOIL polar; numbers in predictions/data/README.md."""
    ref = _xfoil_reference()
    a_x, cl_x, cd_x = ref[:, 0], ref[:, 1], ref[:, 2]
    k = int(np.argmin(np.abs(polar9.re - 5e4)))
    assert polar9.re[k] == 5e4
    a_n = np.degrees(polar9.alpha_rad)
    cl_n, cd_n = polar9.cl[k], polar9.cd[k]
    # lift slope over 0..5 deg (XFOIL 8.22 /rad at this Reynolds number, laminar-bubble steepened)
    s_x, s_n = _slope_0_5(a_x, cl_x), _slope_0_5(a_n, cl_n)
    assert s_n == pytest.approx(s_x, rel=0.08)
    # zero-lift angle (XFOIL about -0.3 deg: laminar separation at this Re)
    i = np.nonzero((cl_x[:-1] <= 0) & (cl_x[1:] > 0) & (a_x[:-1] > -3))[0][0]
    z_x = a_x[i] - cl_x[i] * (a_x[i + 1] - a_x[i]) / (cl_x[i + 1] - cl_x[i])
    assert math.degrees(float(polar9.zero_lift_angle(5e4))) == pytest.approx(z_x, abs=0.4)
    # drag at Cl = 0.5
    assert _cd_at_cl(cl_n, cd_n, 0.5, a_n) == pytest.approx(_cd_at_cl(cl_x, cd_x, 0.5, a_x), rel=0.10)
    # over the attached range -4..8 deg Cl agrees to 0.1
    m = (a_x >= -4) & (a_x <= 8)
    assert np.max(np.abs(np.interp(a_x[m], a_n, cl_n) - cl_x[m])) < 0.1
    # the default table (n_crit 7, tunnel turbulence) has less laminar separation: lower drag at Cl = 0.5
    cd7 = _cd_at_cl(polar.cl[k], polar.cd[k], 0.5, a_n)
    assert cd7 < _cd_at_cl(cl_x, cd_x, 0.5, a_x)
