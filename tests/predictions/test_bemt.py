"""BEMT (Section 3.2): validation against APC's Table D.2, closed forms, the thesis's
equations 3.122-3.126, the 0.3 R / 0.98 R treatment and failure reporting."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

from whirlrig.predictions.bemt import (
    OperatingPoint, options_from_rig, propeller_performance, solve_bemt)
from whirlrig.predictions.geometry import (
    BladeTable, Hub, Material, Rotor, load_performance_table, packaged_performance, rotor_from_rig)
from whirlrig.predictions.polars import LinearAirfoil
from whirlrig.base.config import load_rig
from whirlrig.base.errors import ModelError

REPO = Path(__file__).resolve().parents[2]
DATA = REPO / "predictions" / "data"
THESIS_VALUES = REPO / "tests" / "data" / "thesis_values.yaml"     # vendored, with provenance
OMEGA_2000 = 2000 * 2 * math.pi / 60


@pytest.fixture(scope="module")
def rig():
    return load_rig("flexible_pylon")


@pytest.fixture(scope="module")
def rotor(rig):
    return rotor_from_rig(rig)


@pytest.fixture(scope="module")
def apc2000():
    return load_performance_table(DATA / "apc_15_75x13_3_performance_2000rpm.csv")


@pytest.fixture(scope="module")
def perf2000(rotor, rig, apc2000):
    return propeller_performance(rotor, apc2000["v_m_s"], OMEGA_2000, 1.225, 340.3, 1.46e-5, **options_from_rig(rig))


def test_performance_table_is_the_thesis_table_d2(apc2000):
    assert apc2000["rpm"] == 2000 and len(apc2000["v_m_s"]) == 30
    import yaml

    rows = np.array(yaml.safe_load(THESIS_VALUES.read_text(encoding="utf-8"))["propeller_performance_2000rpm"]["rows"])
    assert len(rows) == 23                     # every 0.92 m/s row of Table D.2 is compared, never fewer
    for v, ct, cp, T, Q in rows:
        i = int(np.argmin(np.abs(apc2000["v_m_s"] - v)))
        assert apc2000["v_m_s"][i] == pytest.approx(v)
        assert (apc2000["ct"][i], apc2000["thrust_N"][i], apc2000["torque_Nm"][i]) == pytest.approx((ct, T, Q))
    assert packaged_performance("APC 15.75x13-3", 2000.0)["thrust_N"][0] == pytest.approx(5.966)
    assert packaged_performance("APC 15.75x13-3", 3000.0) is None


def test_thrust_and_torque_within_15_percent_of_apc_0_to_11_m_s(perf2000, apc2000):
    m = apc2000["v_m_s"] <= 11.0 + 1e-9
    assert m.sum() >= 20
    assert np.all(perf2000.converged)
    dT = perf2000.thrust_N[m] / apc2000["thrust_N"][m] - 1
    dQ = perf2000.torque_Nm[m] / apc2000["torque_Nm"][m] - 1
    assert np.max(np.abs(dT)) < 0.15, dT
    assert np.max(np.abs(dQ)) < 0.15, dQ
    # the coefficients follow APC's definitions c_t = T / (rho n^2 D^4), c_p = P / (rho n^3 D^5)
    n, D = 2000 / 60, 0.4
    assert perf2000.ct == pytest.approx(perf2000.thrust_N / (1.225 * n**2 * D**4))
    assert perf2000.cp[0] == pytest.approx(perf2000.power_W[0] / (1.225 * n**3 * D**5))
    assert perf2000.power_W == pytest.approx(perf2000.torque_Nm * OMEGA_2000)


def test_zero_thrust_speed_within_1_m_s_of_apc(rotor, rig):
    opts = options_from_rig(rig)
    v0 = brentq(lambda v: solve_bemt(rotor, OperatingPoint(v, OMEGA_2000), None, **opts).thrust_N, 8.0, 18.0, xtol=1e-3)
    assert abs(v0 - 13.35) < 1.0, v0


def test_1000_rpm_zero_thrust_speed(rotor, rig):
    # Table D.1: zero thrust at 6.63 m/s. (At rest our thrust is 37 % below APC's at 1000 rpm: the low
    # Reynolds numbers, 4e3-3e4, cost lift in the polars; APC's own figures barely change with Re.)
    om = 1000 * 2 * math.pi / 60
    opts = options_from_rig(rig)
    v0 = brentq(lambda v: solve_bemt(rotor, OperatingPoint(v, om), None, **opts).thrust_N, 3.0, 10.0, xtol=1e-3)
    assert abs(v0 - 6.63) < 1.0, v0


def _rectangular_rotor(n_blades=2, R=0.5, r0=0.05, chord=0.02, twist=lambda r: 0.05 + 0 * r, airfoil=None):
    r = np.linspace(r0, R, 200)
    table = BladeTable(r_m=r, chord_m=np.full(r.shape, chord), thickness_m=np.full(r.shape, 0.1 * chord),
                       twist_rad=twist(r), area_m2=None, pitch_m=None, source="<test>")
    return Rotor(n_blades=n_blades, radius_m=R, r_root_m=r0, airfoil=airfoil or LinearAirfoil(2 * math.pi),
                 c3d=1.0, aspect_ratio=(R - r0) / chord, hub=Hub(0.0, r0, 0.0, 0.0), blade_kind="geometry",
                 twist_mode="table", material=Material(1e9, 4e8, 1000.0), table=table)


@pytest.mark.parametrize("V", [0.0, 2.0])
def test_low_loading_matches_blade_element_momentum_closed_form(V):
    """Small angles, no drag, no swirl: lambda = sqrt((s - lc)^2/4 + s x theta) - (s - lc)/2,
    s = sigma a0 / 8, sigma = N c / (pi R), x = r / R (e.g. Leishman, Principles of Helicopter
    Aerodynamics, eq. 3.60 / 3.131)."""
    omega, R, N, c, a0 = 200.0, 0.5, 2, 0.02, 2 * math.pi
    theta = lambda r: np.arctan(V / (omega * r)) + math.radians(3.0)
    rot = _rectangular_rotor(N, R, 0.05, c, theta)
    r = np.linspace(0.25, 0.95, 8) * R
    res = solve_bemt(rot, OperatingPoint(V, omega), r, r_min_fraction=0.0, r_max_fraction=1.0, n_quad=64)
    assert res.converged
    x = r / R
    s = (N * c / (math.pi * R)) * a0 / 8
    lc = V / (omega * R)
    lam = np.sqrt((s - lc) ** 2 / 4 + s * x * theta(r)) - (s - lc) / 2
    lam_bemt = res.inflow.u_p_m_s / (omega * R)
    assert np.allclose(lam_bemt, lam, rtol=0.01)
    assert np.allclose(res.inflow.axial_induced_m_s, lam * omega * R - V, rtol=0.03)
    # thrust: the closed-form inflow through the blade element, integrated over the blade
    rq, wq = np.polynomial.legendre.leggauss(64)
    rq = 0.05 + (R - 0.05) * (rq + 1) / 2
    wq = wq * (R - 0.05) / 2
    lq = np.sqrt((s - lc) ** 2 / 4 + s * (rq / R) * theta(rq)) - (s - lc) / 2
    T = N * np.sum(wq * 0.5 * 1.225 * (omega * rq) ** 2 * c * a0 * (theta(rq) - lq * R / rq))
    assert res.thrust_N == pytest.approx(T, rel=0.02)


def test_solution_satisfies_thesis_momentum_equations(rotor):
    """eq. 3.125-3.126 (F = 1) vanish at every solved station."""
    op = OperatingPoint(5.0, OMEGA_2000)
    r = np.linspace(0.3, 0.98, 25) * rotor.radius_m
    inf = solve_bemt(rotor, op, r).inflow
    N, c, phi = rotor.n_blades, inf.chord_m, inf.phi_rad
    uP, uT = inf.u_p_m_s, inf.u_t_m_s
    W2 = uP**2 + uT**2
    R1 = inf.axial_induced_m_s - W2 * N * c * (inf.cl * np.cos(phi) - inf.cd * np.sin(phi)) / (8 * np.pi * r * uP)
    R2 = inf.tangential_induced_m_s - W2 * N * c * (inf.cl * np.sin(phi) + inf.cd * np.cos(phi)) / (8 * np.pi * r * uP)
    assert np.max(np.abs(R1)) < 1e-3 * np.max(inf.axial_induced_m_s)
    assert np.max(np.abs(R2)) < 1e-3 * np.max(inf.tangential_induced_m_s)
    assert np.allclose(phi, np.arctan2(uP, uT))                              # eq. 3.123


def test_static_thrust_is_solved_and_continuous(rotor):
    r0 = solve_bemt(rotor, OperatingPoint(0.0, OMEGA_2000))
    r1 = solve_bemt(rotor, OperatingPoint(1e-3, OMEGA_2000))
    assert r0.converged and r0.thrust_N > 4.0
    assert r1.thrust_N == pytest.approx(r0.thrust_N, rel=5e-3)
    assert r1.torque_Nm == pytest.approx(r0.torque_Nm, rel=5e-3)
    assert np.all(r0.inflow.axial_induced_m_s > 0)


def test_held_values_outside_the_bemt_range(rotor):
    R = rotor.radius_m
    r = np.array([rotor.r_root_m, 0.2 * R, 0.3 * R, 0.5 * R, 0.98 * R, 0.99 * R, R])
    inf = solve_bemt(rotor, OperatingPoint(6.0, OMEGA_2000), r).inflow
    va, vt = inf.axial_induced_m_s, inf.tangential_induced_m_s
    assert va[0] == va[1] == va[2] and vt[0] == vt[1] == vt[2]
    assert va[4] == va[5] == va[6] and vt[4] == vt[5] == vt[6]
    assert va[3] != va[2]


def test_no_induced_velocity_option(rotor):
    r = np.linspace(0.05, 0.2, 6)
    inf = solve_bemt(rotor, OperatingPoint(8.0, OMEGA_2000), r, induced=False).inflow
    assert np.all(inf.axial_induced_m_s == 0) and np.all(inf.tangential_induced_m_s == 0)
    assert np.allclose(inf.phi_rad, np.arctan2(8.0, OMEGA_2000 * r))


def test_alpha_eff_and_lift_slope_consistency(rotor):
    inf = solve_bemt(rotor, OperatingPoint(7.0, OMEGA_2000)).inflow
    a0 = rotor.airfoil.lift_slope(rotor.twist(inf.r_m) - inf.phi_rad, inf.reynolds)
    assert np.allclose(inf.lift_slope_1_rad, 0.77 * a0)                    # eq. A.5, C_compr = 1 (M < 0.3)
    assert np.allclose(inf.lift_slope_1_rad * inf.alpha_eff_rad, 0.77 * inf.cl)
    assert np.all(inf.mach < 0.3) and np.all(inf.reynolds > 0)
    assert np.allclose(inf.u0_m_s, inf.reynolds * 1.46e-5 / inf.chord_m)


def test_compressibility_and_eq_a6(rotor):
    om = 6500 * 2 * math.pi / 60                                            # tip Mach about 0.4
    r = np.array([0.05, 0.195])
    inf = solve_bemt(rotor, OperatingPoint(10.0, om), r).inflow
    a0 = rotor.airfoil.lift_slope(rotor.twist(r) - inf.phi_rad, inf.reynolds)
    assert inf.mach[1] > 0.3 > inf.mach[0]
    cc = 1 / np.sqrt(1 - inf.mach[1] ** 2)
    assert inf.lift_slope_1_rad[1] == pytest.approx(0.77 * a0[1] * cc)
    assert inf.lift_slope_1_rad[0] == pytest.approx(0.77 * a0[0])
    off = solve_bemt(rotor, OperatingPoint(10.0, om), r, compressibility=False).inflow
    assert off.lift_slope_1_rad[1] == pytest.approx(0.77 * rotor.airfoil.lift_slope(
        rotor.twist(r[1]) - off.phi_rad[1], off.reynolds[1]))
    # C_3D from eq. A.6 when the rig gives none
    rot6 = rotor_from_rig(load_rig("flexible_pylon", ["propeller.finite_blade_correction_C3D=null"]))
    i6 = solve_bemt(rot6, OperatingPoint(10.0, om), r).inflow
    A = rot6.aspect_ratio
    b = A * np.sqrt(1 - i6.mach**2)
    a6 = rot6.airfoil.lift_slope(rot6.twist(r) - i6.phi_rad, i6.reynolds)
    assert i6.lift_slope_1_rad == pytest.approx(a6 * b / (2 + b) * np.where(i6.mach > 0.3, 1 / np.sqrt(1 - i6.mach**2), 1))


def test_tip_and_hub_loss_reduce_thrust(rotor):
    op = OperatingPoint(4.0, OMEGA_2000)
    base = solve_bemt(rotor, op).thrust_N
    tip = solve_bemt(rotor, op, tip_loss=True)
    hub = solve_bemt(rotor, op, hub_loss=True)
    assert tip.converged and hub.converged
    assert tip.thrust_N < base and hub.thrust_N < base
    assert tip.thrust_N > 0.8 * base


def test_gaudemaris_free_stream_twist_gives_no_steady_lift():
    rig = load_rig("gaudemaris_test_case")
    rot = rotor_from_rig(rig)
    res = solve_bemt(rot, OperatingPoint(150.0, 157.0), np.linspace(0.1, 1.2, 7), **options_from_rig(rig))
    assert res.converged
    assert np.allclose(res.inflow.cl, 0.0, atol=1e-12) and res.thrust_N == pytest.approx(0.0, abs=1e-9)
    assert np.allclose(res.inflow.lift_slope_1_rad, 6.2832)
    assert np.allclose(res.inflow.phi_rad, np.arctan2(150.0, 157.0 * np.linspace(0.1, 1.2, 7)))


class _HoleyAirfoil(LinearAirfoil):
    """A polar with a hole: no data (NaN) above a Reynolds number."""

    def coefficients(self, alpha_rad, re=None):
        cl, cd, cm = super().coefficients(alpha_rad, re)
        bad = np.asarray(re) > 6.0e4
        return np.where(bad, np.nan, cl), np.where(bad, np.nan, cd), cm


def test_impossible_station_is_reported_not_dropped():
    rot = _rectangular_rotor(airfoil=_HoleyAirfoil(2 * math.pi, 0.0, 0.01))
    op = OperatingPoint(3.0, 200.0)
    r = np.linspace(0.2, 0.45, 6)
    res = solve_bemt(rot, op, r)
    re_of = lambda x: np.hypot(3.0, 200.0 * np.asarray(x)) * 0.02 / 1.46e-5
    assert not res.converged
    assert len(res.failed_r_m) > 0
    assert np.all(re_of(res.failed_r_m) > 0.95 * 6e4)                       # exactly the stations in the hole
    assert np.all(~res.inflow.converged[re_of(r) > 1.05 * 6e4])
    assert np.all(res.inflow.converged[re_of(r) < 0.95 * 6e4]) and res.inflow.converged[0]
    assert np.all(np.isfinite(res.inflow.axial_induced_m_s))                 # interpolated, flagged
    assert any("no root" in w for w in res.warnings)
    with pytest.raises(ModelError, match="no root"):
        solve_bemt(rot, op, r, strict=True)


def test_bad_operating_point_and_stations(rotor):
    with pytest.raises(ValueError):
        solve_bemt(rotor, OperatingPoint(5.0, -10.0))
    with pytest.raises(ValueError, match="on the blade"):
        solve_bemt(rotor, OperatingPoint(5.0, 200.0), [0.3])
