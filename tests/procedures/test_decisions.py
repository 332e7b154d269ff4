"""Go/no-go under uncertainty (issue 10): damping verdicts with their std, the damping interlock, the step
decision's every path, the governing margin, the step rule, and a growing mode tripping at once."""

from __future__ import annotations

from dataclasses import replace

import pytest
from fakerig import fake_prediction
from world import World, campaign_plan, drive, small_plan, transitions

from whirlrig.base.clock import NS_PER_S
from whirlrig.procedures.commands import (Assessment, Excite, ModeEstimate, MotorOff, Observations,
                                          RequestAssessment, SetTunnelSpeed)
from whirlrig.procedures.decisions import Decision, governing_margin, mode_verdicts, step_decision
from whirlrig.procedures.interlocks import DampingLimit, InterlockContext, damping_verdict, distinct, one_sided_z
from whirlrig.procedures.machine import ProcedureMachine, State
from whirlrig.procedures.plan import StepRule

Z95 = one_sided_z(0.95)
AT_SPEED = InterlockContext(state="ASSESS", spun_up=True, heartbeat_on=True)


def _a(zb, sb, zf=0.02, sf=0.0005, v=9.5, vc=None, bw=True, error="", **kw):
    modes = ((ModeEstimate("backward", 1.9, zb, 0.01, sb, **kw),) if bw else ()) + \
            (ModeEstimate("forward", 3.6, zf, 0.01, sf),)
    return Assessment(1, 1, v, 2000.0, 0, 1, modes, vc, None if vc is None else (vc - 0.3, vc + 0.3), error)


# ------------------------------------------------------------------------------------ the verdicts

@pytest.mark.parametrize("zeta,std,verdict", [
    (0.010, 0.0005, "clear"),          # 16 std above the 0.2 % limit
    (0.003, 0.001, "undecided"),       # 1 std above it: too uncertain (std > half the distance)
    (0.0010, 0.002, "undecided"),      # below it by half a std: no significant violation either
    (0.0015, 0.0002, "violated"),      # 0.15 +- 0.02 %: the 95 % upper bound 0.183 % < 0.2 %
    (-0.003, 0.001, "growing"),        # upper bound -0.14 % < 0: a significantly growing mode
    (-0.001, 0.002, "undecided"),      # negative point estimate, but not significantly so (nor below 0.2 %)
    (float("nan"), 0.001, "undecided"),
])
def test_damping_verdict_uses_the_estimate_and_its_std(zeta, std, verdict):
    assert damping_verdict(zeta, std, 0.002, Z95, 0.5) == verdict


def test_the_confidence_and_the_undecided_fraction_move_the_boundaries():
    # 0.15 +- 0.04 %: violated on the point estimate (confidence 0.5), not at 95 %
    assert damping_verdict(0.0015, 0.0004, 0.002, one_sided_z(0.5)) == "violated"
    assert damping_verdict(0.0015, 0.0004, 0.002, Z95) != "violated"
    # 0.30 +- 0.06 %: 1.67 std clear: undecided at fraction 0.5, clear at 1.0
    assert damping_verdict(0.003, 0.0006, 0.002, Z95, 0.5) == "undecided"
    assert damping_verdict(0.003, 0.0006, 0.002, Z95, 1.0) == "clear"
    assert damping_verdict(0.0015, None, 0.002, Z95) == "violated"          # no std: the point estimate


def test_trip_numbers_are_printed_with_enough_digits_to_differ_from_the_limit():
    assert distinct(0.00199, 0.002, 2, 100.0) == ("0.199", "0.200")
    assert distinct(0.0012, 0.002, 2, 100.0) == ("0.12", "0.20")
    assert distinct(10.004, 10.0, limit_g=True) == ("10.004", "10")


# ------------------------------------------------------------------------------- the damping interlock

def test_damping_interlock_never_trips_on_an_undecided_estimate():
    lk = DampingLimit(0.002)
    # point estimate below the limit, std larger than the value: issue 10's complaint
    assert lk.check(0, Observations(), replace(AT_SPEED, assessment=_a(0.0012, 0.0015))) is None


def test_damping_interlock_trips_on_a_significant_violation_with_the_numbers():
    lk = DampingLimit(0.002)
    t = lk.check(5, Observations(), replace(AT_SPEED, assessment=_a(0.00195, 0.00001)))
    assert t is not None and t.t_ns == 5
    assert "backward whirl mode damping ratio 0.19 % below the limit 0.20 % at 9.50 m/s" in t.reason
    assert "(std 0.001 %, 95 % upper bound 0.197 % < 0.200 %)" in t.reason


def test_damping_interlock_trips_at_once_on_any_significantly_growing_mode():
    lk = DampingLimit(0.002, modes=("backward",))
    # the forward mode is not one the limit tracks, but a growing mode trips whatever its name
    t = lk.check(0, Observations(), replace(AT_SPEED, assessment=_a(0.01, 0.0005, zf=-0.004, sf=0.001)))
    assert t is not None and t.reason.startswith("forward mode growing: damping ratio -0.400 %")
    assert "upper bound -0.236 % < 0" in t.reason
    # not significant: no trip
    assert DampingLimit(0.002, modes=("backward",)).check(
        0, Observations(), replace(AT_SPEED, assessment=_a(0.01, 0.0005, zf=-0.001, sf=0.002))) is None


# ------------------------------------------------------------------------------- the step decision

def _plan(*extra):
    return small_plan("acquisition.max_holds=2", *extra)


def test_step_decision_every_path():
    plan = _plan()
    pred = fake_prediction(11.4)
    # clear: go, with the modes and their distance to the limit in the reason and the data
    d, why, data = step_decision(plan, _a(0.008, 0.0005), pred, 10.0, 0)
    assert d is Decision.GO and "backward 0.80±0.05 % (+0.60 % from the limit, clear)" in why
    assert data["modes"][0]["verdict"] == "clear" and data["modes"][0]["distance_to_limit"] == pytest.approx(0.006)
    # the backward mode not identified: a fresh window, then go on after max_holds
    d, why, data = step_decision(plan, _a(0.008, 0.0005, bw=False), pred, 10.0, 0)
    assert d is Decision.HOLD and data["window"] == "fresh" and "not identified" in why
    d, why, _ = step_decision(plan, _a(0.008, 0.0005, bw=False), pred, 10.0, 2)
    assert d is Decision.GO and "after 2 hold(s)" in why
    d, why, data = step_decision(plan, _a(0.008, 0.0005, error="record too short"), pred, 10.0, 0)
    assert d is Decision.HOLD and why == "record too short"
    # undecided: the dwell extended, up to max_holds
    d, why, data = step_decision(plan, _a(0.003, 0.001), pred, 10.0, 0)
    assert d is Decision.HOLD and data["window"] == "extended" and "dwell extended (1/2)" in why
    # still undecided after max_holds: above the limit -> go (on_undecided: go) or stop; below -> trip
    d, why, _ = step_decision(plan, _a(0.003, 0.001), pred, 10.0, 2)
    assert d is Decision.GO and "stepping on as the plan says" in why
    d, why, _ = step_decision(_plan("acquisition.on_undecided=stop"), _a(0.003, 0.001), pred, 10.0, 2)
    assert d is Decision.STOP and "on_undecided: stop" in why
    d, why, _ = step_decision(plan, _a(0.0015, 0.002), pred, 10.0, 2)
    assert d is Decision.TRIP and "below the limit" in why
    # violated or growing (the interlock trips first; with it off the step decision still never steps up)
    d, why, _ = step_decision(plan, _a(0.0015, 0.0001), pred, 10.0, 0)
    assert d is Decision.STOP and "violated" in why
    # the next step past a margin: stop, naming the V_crit and the margin
    d, why, _ = step_decision(_plan("limits.margin_predicted_v_crit_m_s=0.0"), _a(0.008, 0.0005), fake_prediction(9.9),
                              10.0, 0)
    assert d is Decision.STOP and "margin of -0.10 m/s to the predicted V_crit 9.90 m/s" in why
    d, why, _ = step_decision(_plan("limits.margin_extrapolated_v_crit_m_s=0.0"), _a(0.008, 0.0005, vc=9.8), pred,
                              10.0, 0)
    assert d is Decision.STOP and "extrapolated V_crit 9.80" in why
    # the last step: go (the machine spins down)
    d, why, _ = step_decision(plan, _a(0.008, 0.0005), pred, None, 0)
    assert d is Decision.GO and why.startswith("last step assessed")


def test_a_model_mismatch_is_flagged_beyond_three_std():
    a = _a(0.008, 0.0005, predicted_frequency_hz=1.9, predicted_damping_ratio=0.0095)     # 3.0 std: agrees
    assert not a.mismatch
    a = _a(0.008, 0.0005, predicted_frequency_hz=1.9, predicted_damping_ratio=0.0096)     # 3.2 std
    assert a.mismatch and mode_verdicts(a, _plan())[0].mismatch
    a = _a(0.008, 0.0005, predicted_frequency_hz=1.95, predicted_damping_ratio=0.008)     # 5 std in frequency
    assert a.mismatch and a.to_json()["mismatch"] is True


def test_the_governing_margin_is_always_the_smaller():
    pred = fake_prediction(11.4)
    assert governing_margin(10.0, pred, 12.0) == (pytest.approx(1.4), "predicted", 11.4)
    assert governing_margin(10.0, pred, 10.9) == (pytest.approx(0.9), "extrapolated", 10.9)
    assert governing_margin(10.0, None, None) is None and governing_margin(None, pred, 10.9) is None


def test_step_rule_shrinks_the_step_with_the_margin():
    rule = StepRule(0.5, 0.2)
    assert rule.next_speed(9.0, 9.5, 3.0) == 9.5            # half of 3 m/s is more than the planned 0.5 m/s
    assert rule.next_speed(9.5, 10.0, 0.7) == pytest.approx(9.85)
    assert rule.next_speed(9.85, 10.0, 0.2) == 10.0         # the smallest step reaches the planned one
    assert rule.next_speed(10.0, 10.5, -0.3) == pytest.approx(10.2)     # past V_crit: the smallest step
    assert rule.next_speed(9.0, 9.5, None) == 9.5


def test_step_rule_inserts_steps_as_the_margin_to_the_lower_v_crit_falls():
    plan = campaign_plan({"tunnel": {"step_rule": {"fraction_of_margin": 0.5, "min_step_m_s": 0.2}}})
    # predicted 11.4; the extrapolation is lower (10.2): it governs
    w = World(plan, v_crit_extrapolated=lambda v: 10.2)
    m = ProcedureMachine(plan)
    drive(m, w, 600)
    assert m.state is State.DONE
    speeds = [c.v_m_s for _, c in w.commands if isinstance(c, SetTunnelSpeed)]
    assert speeds == [9.0, 9.5, pytest.approx(9.85), 10.0]
    assert [st.index for st in m.steps] == [0, 1, 2, 3] and m.n_steps == 4


# ------------------------------------------------------------------------------- in the machine

def test_a_significantly_growing_mode_trips_at_once():
    plan = small_plan()
    w = World(plan, zeta=lambda v: 0.01 if v < 9.2 else -0.004, zeta_std=0.001)
    m = ProcedureMachine(plan)
    drive(m, w, 600)
    assert m.state is State.SAFE and m.exit_code == 3 and m.trip.interlock == "damping"
    assert "backward mode growing: damping ratio -0.400 % at 9.50 m/s" in m.reason
    # at once: in the tick the step's assessment arrived (one tick after the request), the motor first
    t_req = [t for t, c in w.commands if isinstance(c, RequestAssessment)][1]
    assert m.trip.t_ns == m.trip.since_ns == t_req + int(plan.tick_s * NS_PER_S)
    t_off = [t for t, c in w.commands if isinstance(c, MotorOff)][0]
    assert t_off == m.trip.t_ns
    assert not any(isinstance(c, (Excite, SetTunnelSpeed)) for t, c in w.commands if t >= t_req)
    assert len(m.assessments) == 2 and ("ASSESS", "STOPPING") in transitions(m)


def test_a_significant_violation_trips_an_undecided_one_extends_the_dwell():
    # 0.15 +- 0.01 %: significant -> the interlock trips at the step
    plan = small_plan()
    w = World(plan, zeta=lambda v: 0.01 if v < 9.2 else 0.0015, zeta_std=0.0001)
    m = ProcedureMachine(plan)
    drive(m, w, 600)
    assert m.trip.interlock == "damping" and "0.15 % below the limit 0.20 %" in m.reason
    # 0.15 +- 0.2 %: undecided -> the dwell is extended (same speed, one more tap, the window kept); still
    # undecided and below the limit after max_holds: the damping criterion stops the rig
    w = World(plan, zeta=lambda v: 0.01 if v < 9.2 else 0.0015, zeta_std=0.002)
    m = ProcedureMachine(plan)
    drive(m, w, 600)
    reqs = [c for _, c in w.commands if isinstance(c, RequestAssessment)]
    assert [(r.step_index, r.extension) for r in reqs] == [(0, 0), (1, 0), (1, 1)]
    assert reqs[2].t0_ns == reqs[1].t0_ns and reqs[2].t1_ns > reqs[1].t1_ns and len(reqs[2].tap_times_ns) == 2
    assert m.state is State.SAFE and m.trip.interlock == "damping" and "not cleared after 1 extension" in m.reason
    dec = [e for e in m.events if e.kind.value == "decision"]
    assert dec[1].data["window"] == "extended" and dec[1].data["modes"][0]["verdict"] == "undecided"


#: a sustained backward-whirling line at the predicted backward mode (analysis.oscillation.Oscillation.to_dict)
_LCO = {"frequency_hz": 2.1954, "whirl": "backward", "whirl_phase_deg": 87.5, "amplitude": [0.67, 0.81],
        "power_over_background": 20.2, "near_mode": "backward", "predicted_frequency_hz": 2.1758}


def test_a_sustained_oscillation_at_the_backward_mode_extends_the_dwell_then_trips():
    """No backward mode, a stationary backward-whirling line where it is predicted: a limit cycle or a
    lightly damped mode (scale 1 / (2 pi f T)). The dwell is extended (a mode's phase diffuses in a longer
    window); still sustained after max_holds: SAFE on the damping criterion, never a step up."""
    plan = _plan()
    a = replace(_a(0.008, 0.0005, bw=False), t1_ns=30 * NS_PER_S, oscillations=(_LCO,))
    d, why, data = step_decision(plan, a, fake_prediction(11.4), 10.0, 0)
    assert d is Decision.HOLD and data["window"] == "extended" and data["oscillation"]["frequency_hz"] == 2.1954
    assert why.startswith("sustained backward-whirl oscillation at 2.195 Hz (20x the background) over 30 s where the "
                          "backward mode is predicted (2.176 Hz) and no mode identified")
    assert "a limit cycle, or a lightly damped mode this window cannot tell from one (1 / (2 pi f T) = 0.24 %)" in why
    assert why.endswith("tell them apart (1/2)")
    d, why, _ = step_decision(plan, a, fake_prediction(11.4), 10.0, 2)
    assert d is Decision.TRIP and why.startswith("still sustained after 2 extension(s): sustained backward-whirl")
    # an identified backward mode decides as before (the line is only reported); a failed window is refreshed
    d, _, data = step_decision(plan, replace(_a(0.008, 0.0005), oscillations=(_LCO,)), fake_prediction(11.4), 10.0, 0)
    assert d is Decision.GO and "oscillation" not in data
    d, why, data = step_decision(plan, replace(a, error="record too short"), fake_prediction(11.4), 10.0, 0)
    assert d is Decision.HOLD and data["window"] == "fresh" and why == "record too short"
    # a line at the forward mode, or at none, does not stand for the backward mode
    fwd = dict(_LCO, near_mode="forward", whirl="forward")
    d, _, data = step_decision(plan, replace(a, oscillations=(fwd,)), fake_prediction(11.4), 10.0, 0)
    assert d is Decision.HOLD and data["window"] == "fresh"


def test_a_limit_cycle_in_the_machine_ends_safe_motor_first_after_one_extension():
    plan = small_plan()
    w = World(plan, modes=lambda v, rpm, phase: (() if v > 9.2 else (ModeEstimate("backward", 1.9, 0.01, 0.01, 5e-4),))
              + (ModeEstimate("forward", 3.6, 0.02, 0.01, 5e-4),),
              oscillations=lambda v, window_s: (_LCO,) if v > 9.2 else ())
    m = ProcedureMachine(plan)
    drive(m, w, 600)
    reqs = [(t, c) for t, c in w.commands if isinstance(c, RequestAssessment)]
    assert [(c.step_index, c.extension) for _, c in reqs] == [(0, 0), (1, 0), (1, 1)]
    assert m.state is State.SAFE and m.exit_code == 3 and m.trip.interlock == "damping"
    assert "still sustained after 1 extension(s): sustained backward-whirl oscillation at 2.195 Hz" in m.reason
    # in the tick the extended window's assessment arrived, the motor first; nothing excited or stepped after
    t_req = reqs[-1][0]
    assert m.trip.t_ns == t_req + int(plan.tick_s * NS_PER_S)
    assert [t for t, c in w.commands if isinstance(c, MotorOff)][0] == m.trip.t_ns
    assert not any(isinstance(c, (Excite, SetTunnelSpeed)) for t, c in w.commands if t >= t_req)
    ev = [e for e in m.events if e.kind.value == "assessment"]
    assert ev[1].data["oscillations"] == [_LCO]


def test_step_events_show_damping_std_distance_v_crit_interval_step_and_mismatch():
    plan = small_plan()
    w = World(plan, v_crit_extrapolated=lambda v: 11.2)
    m = ProcedureMachine(plan)
    drive(m, w, 600)
    ev = [e for e in m.events if e.kind.value == "assessment"]
    assert len(ev) == 3
    msg = ev[1].message
    assert msg.startswith("step 2 at 9.50 m/s: backward 1.900 Hz 1.00±0.05 %")
    assert "[+0.80 % from the limit]" in msg and "V_crit extrapolated 11.20 m/s [10.90, 11.50]" in msg
    assert "V_crit predicted 11.40 m/s (prior model)" in msg
    assert "margin +1.70 m/s to the extrapolated V_crit" in msg
    assert ev[1].data["step_number"] == 2 and ev[1].data["mismatch"] is False


def test_an_identification_warning_reaches_the_step_event_at_warning_level():
    """A limit cycle (or any other warning of the identification) is in the step's event, which the
    console shows (WARNING); a step without one stays INFO."""
    from whirlrig.procedures.events import EventLevel

    lc = "limit cycle: the mode at 1.900 Hz grew into a constant amplitude (8.5, channels in quadrature)"
    plan = small_plan()
    m = ProcedureMachine(plan)
    drive(m, World(plan, warnings=lambda v: (lc,) if v > 9.2 else ()), 600)
    ev = [e for e in m.events if e.kind.value == "assessment"]
    assert ev[0].level == EventLevel.INFO and ev[0].data["warnings"] == []
    assert ev[1].level == EventLevel.WARNING and ev[1].message.endswith("; " + lc) and ev[1].data["warnings"] == [lc]


def test_no_v_crit_margin_is_computed_against_a_falling_tunnel_speed():
    from whirlrig.procedures.interlocks import VcritMargin

    pred = fake_prediction(9.0)
    for state, armed in (("ACQUIRE", True), ("SET_SPEED", True), ("SPIN_DOWN", False), ("STOPPING", False),
                         ("SAFE", False)):
        lk = VcritMargin("predicted", -0.3, persistence_s=0.0)
        t = lk.check(0, Observations(tunnel_speed_m_s=10.0), InterlockContext(state=state, prediction=pred))
        assert (t is not None) is armed, state
