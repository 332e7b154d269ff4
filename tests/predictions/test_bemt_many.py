"""The BEMT of a sweep solved at once (vectorised across speeds) is the BEMT of each speed alone."""

import math

import numpy as np
import pytest

from whirlrig.base.config import load_rig
from whirlrig.predictions.bemt import InflowFunction, OperatingPoint, options_from_rig, solve_bemt, solve_bemt_many
from whirlrig.predictions.geometry import gauss_stations, rotor_from_rig


@pytest.mark.parametrize("name", ["flexible_pylon", "gaudemaris_test_case"])
def test_many_speeds_at_once_equal_one_at_a_time(name):
    rig = load_rig(name)
    rotor = rotor_from_rig(rig)
    opts = options_from_rig(rig)
    r, _ = gauss_stations(rotor.r_root_m, rotor.radius_m, 24)
    om = float(rig.operating.rotor_speed_rpm) * 2 * math.pi / 60
    ops = [OperatingPoint(v, om) for v in (0.0, 1e-3, 3.0, 7.0, 9.95, 13.0, -2.0)] + [OperatingPoint(5.0, 0.0)]
    many = solve_bemt_many(rotor, ops, r, **opts)
    for op, a in zip(ops, many):
        b = solve_bemt(rotor, op, r, **opts)
        assert a.warnings == b.warnings and a.failed_r_m == b.failed_r_m
        assert a.thrust_N == pytest.approx(b.thrust_N, rel=1e-12, abs=1e-12)
        for field in ("phi_rad", "axial_induced_m_s", "tangential_induced_m_s", "lift_slope_1_rad", "alpha_eff_rad"):
            np.testing.assert_allclose(getattr(a.inflow, field), getattr(b.inflow, field), rtol=1e-12, atol=1e-13)
        assert a.inflow.free_stream_m_s == op.v_m_s and a.inflow.rotor_speed_rad_s == op.omega_rad_s


def test_inflow_function_prefetch_and_lookups():
    rig = load_rig("flexible_pylon")
    rotor = rotor_from_rig(rig)
    r, _ = gauss_stations(rotor.r_root_m, rotor.radius_m, 12)
    fn = InflowFunction(rotor, r, OperatingPoint(0.0, 0.0), options_from_rig(rig), max_points=4)
    got = fn.prefetch([7.0, 8.0, 7.0], 209.4)
    assert got[0] is got[2] and fn(8.0, 209.4) is got[1]                # remembered, looked up
    alone = solve_bemt(rotor, OperatingPoint(8.0, 209.4), r, **options_from_rig(rig)).inflow
    np.testing.assert_allclose(got[1].phi_rad, alone.phi_rad, rtol=1e-12)
    fn.prefetch([9.0, 10.0, 11.0], 209.4)                                 # over max_points: the memo restarts
    assert len(fn._memo) <= 4 and fn(9.0, 209.4).free_stream_m_s == 9.0
