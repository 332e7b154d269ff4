"""Taps sized in force (issue 11): the impulse lowered until the predicted response stays within a fraction
of the acceleration limits at every planned speed; a rehearsal never trips on its own excitation, with the
flexible-blade twin too (issue 11 quotes 13.6 rad/s2 against 10 at 7 m/s for the unsized 0.004 N.m.s tap)."""

from __future__ import annotations

from dataclasses import replace

import pytest

from whirlrig.base.config import load_rig
from whirlrig.drivers.rigset import open_rig_devices
from whirlrig.procedures.campaign_model import CampaignModel, tap_points
from whirlrig.procedures.commands import PredictionSummary
from whirlrig.procedures.decisions import tap_impulse
from whirlrig.procedures.operator import ScriptedOperator
from whirlrig.procedures.plan import load_plan
from whirlrig.rig.wiring import build_runner


@pytest.fixture(scope="module")
def sized():
    rig = load_rig("flexible_pylon")
    plan = load_plan("demonstrator", rig=rig)
    cm = CampaignModel(rig, plan)
    taps = cm.taps(cm.tap_model())
    return rig, plan, PredictionSummary(plan.rotor_speed_rpm, None, None, taps=taps)


def test_every_planned_point_has_a_predicted_tap_response(sized):
    rig, plan, pred = sized
    assert {(t.v_m_s, t.rpm) for t in pred.taps} == set(tap_points(plan))
    # the response per N.m.s falls slowly with speed on the demonstrator (aerodynamic damping of the
    # forward mode): 7 m/s is the hardest point
    peaks = [t.peak_per_N_m_s for t in pred.taps if t.v_m_s > 0]
    assert all(p > 0 for p in peaks) and max(peaks) == pytest.approx(peaks[0], rel=0.05)


def test_taps_sized_in_force_stay_within_the_fraction_of_the_limits_at_every_speed(sized):
    rig, plan, pred = sized
    lim = plan.limits
    lowered = 0
    for st in plan.steps + plan.ground_steps:
        rpm = plan.rotor_speed_rpm if st.rpm is None else st.rpm
        imp, why = tap_impulse(st, pred, lim, rpm)
        t = pred.tap(st.v_m_s, rpm)
        frac = st.excitation.max_response_fraction
        assert imp <= st.excitation.impulse_N_m_s
        assert imp * t.peak_per_N_m_s <= frac * lim.accel_peak_rad_s2 * (1 + 1e-9)
        assert imp * t.rms_per_N_m_s <= frac * lim.accel_rms_rad_s2 * (1 + 1e-9)
        if why:
            lowered += 1
            assert "tap sized to" in why and "50 % of the limits 10 and 4 rad/s2" in why
    # the plan's 0.004 N.m.s would reach 6.3 rad/s2 peak and 2.9 rad/s2 RMS at 7 m/s: lowered there
    assert lowered >= 1
    # without the rule (max_response_fraction null) the plan's impulse stands
    st = replace(plan.steps[0], excitation=replace(plan.steps[0].excitation, max_response_fraction=None))
    assert tap_impulse(st, pred, lim, plan.rotor_speed_rpm) == (st.excitation.impulse_N_m_s, "")


def test_a_flexible_blade_rehearsal_never_trips_on_its_own_taps():
    rig = load_rig("flexible_pylon", ["sim.flexible_blades=true"])
    plan = load_plan("demonstrator", ["tunnel.steps.range.stop_m_s=7.5", "acquisition.dwell_s=12",
                                      "ground_test.enabled=false", "safety.tick_s=0.05",
                                      "tunnel.settle_time_s=2", "rotor.settle_time_s=1"], rig=rig)
    devs = open_rig_devices(rig, "sim", seed=3)
    runner = build_runner(rig, plan, devs, operator=ScriptedOperator(devs.clock), max_duration_s=600.0)
    try:
        res = runner.run()
    finally:
        devs.close()
    assert res.outcome == "done" and res.trip is None, res.reason
    # the ground test left out to keep this test short (its taps are sized the same way: the test above); a 50 ms
    # tick, the loop's period: the acceleration monitor's peak is over its 1 s window of samples, seen whole at
    # every tick, and the taps' size does not depend on it
    taps = [e for e in res.events if e.message.startswith("tap sized to")]
    assert len(taps) == 2
    # what the acceleration interlock saw stayed below its trip level, with room to spare
    assert res.max_abs_accel < 0.8 * plan.limits.accel_peak_rad_s2, res.max_abs_accel
