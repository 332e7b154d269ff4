"""The procedure state machine on its own: no devices, no threads, no sleeps."""

from __future__ import annotations

import pytest
from fakerig import fake_prediction
from world import World, campaign_plan, drive, small_plan, transitions

from whirlrig.procedures.commands import (ComputePrediction, Excite, Finish, MotorOff, Observations, Prompt,
                                          RequestAssessment, SetRotorSpeed, SetTunnelSpeed, StopHeartbeat,
                                          TunnelStop, UpdateModel)
from whirlrig.procedures.events import EventKind, ExitCode
from whirlrig.procedures.machine import (RESUME_TARGET, SKIPPABLE, TRANSITIONS, IllegalTransition,
                                         ProcedureMachine, State, check_transition)
from whirlrig.base.clock import NS_PER_S

S = State
SEEN: set = set()          # transitions observed across this module's scenarios (checked at the end)


def run_machine(plan=None, world=None, until_s=600.0, **mkw):
    plan = plan or small_plan()
    m = ProcedureMachine(plan, **mkw)
    w = world or World(plan)
    cmds = drive(m, w, until_s)
    SEEN.update(transitions(m))
    return m, w, cmds


def all_commands(cmds):
    return [c for _, cs in cmds for c in cs]


# ---------------------------------------------------------------------------------------- the table

def test_transition_table_is_data_and_consistent():
    assert set(TRANSITIONS) == set(State)
    terminal = (S.DONE, S.SAFE, S.UNSAFE_UNCONFIRMED)
    for s, targets in TRANSITIONS.items():
        assert all(isinstance(t, State) for t in targets)
        if s not in terminal + (S.STOPPING,):
            # issue 9: a trip or abort stops the rig (STOPPING); SAFE only once it is confirmed at rest
            assert S.STOPPING in targets, f"{s} must reach STOPPING (trip or abort from any state)"
            assert S.SAFE not in targets, f"{s} must not claim SAFE before the rig is at rest"
    assert TRANSITIONS[S.STOPPING] == frozenset({S.SAFE, S.UNSAFE_UNCONFIRMED})
    assert all(TRANSITIONS[t] == frozenset() for t in terminal)
    assert set(RESUME_TARGET.values()) <= TRANSITIONS[S.PAUSED]
    for s in RESUME_TARGET:
        assert S.PAUSED in TRANSITIONS[s]
    for s in SKIPPABLE:
        assert S.SET_SPEED in TRANSITIONS[s] and S.SPIN_DOWN in TRANSITIONS[s]


@pytest.mark.parametrize("source,target", [(S.IDLE, S.ACQUIRE), (S.DONE, S.IDLE), (S.SAFE, S.SPIN_UP),
                                           (S.PREFLIGHT, S.SET_SPEED), (S.SPIN_DOWN, S.SET_SPEED)])
def test_illegal_transition_raises_named_error(source, target):
    with pytest.raises(IllegalTransition) as err:
        check_transition(source, target)
    assert f"{source.value} -> {target.value}" in str(err.value)
    assert err.value.source is source and err.value.target is target


def test_machine_refuses_an_illegal_transition_internally():
    m = ProcedureMachine(small_plan())
    with pytest.raises(IllegalTransition):
        m._go(S.ACQUIRE, "test")
    assert m.state is S.IDLE


def test_time_must_not_go_backwards():
    m = ProcedureMachine(small_plan())
    m.tick(10, Observations())
    with pytest.raises(ValueError, match="backwards"):
        m.tick(5, Observations())


# ---------------------------------------------------------------------------------------- the campaign

def test_first_ticks_are_messages_like_a_bluesky_plan():
    plan = small_plan()
    m = ProcedureMachine(plan)
    w = World(plan)
    first = m.tick(0, w.obs(0))
    assert first == [ComputePrediction(v_m_s=(8.0, 11.0), rpm=2000.0)]
    w.apply(0, first)
    second = m.tick(20_000_000, w.obs(20_000_000))
    assert second == [SetRotorSpeed(2000.0)]
    assert m.state is S.SPIN_UP


def test_full_campaign_runs_every_step_and_ends_done():
    plan = small_plan()
    m, w, cmds = run_machine(plan)
    assert m.state is S.DONE and m.exit_code == ExitCode.DONE and m.outcome == "done"
    c = all_commands(cmds)
    assert [x.v_m_s for x in c if isinstance(x, SetTunnelSpeed)] == [9.0, 9.5, 10.0]
    assert sum(isinstance(x, Excite) for x in c) == 3
    reqs = [x for x in c if isinstance(x, RequestAssessment)]
    assert [r.step_index for r in reqs] == [0, 1, 2]
    for r in reqs:                                   # each window is the dwell, from the tap on
        assert (r.t1_ns - r.t0_ns) / NS_PER_S == pytest.approx(plan.steps[0].dwell_s, abs=0.03)
    assert isinstance(c[-1], Finish) and c[-1].exit_code == 0
    order = [type(x) for x in c[-4:]]
    assert order == [TunnelStop, MotorOff, StopHeartbeat, Finish] or MotorOff in order
    seq = [s for _, s in transitions(m)]
    assert seq[:3] == ["PREFLIGHT", "SPIN_UP", "SET_SPEED"] and seq[-2:] == ["SPIN_DOWN", "DONE"]
    assert seq.count("ASSESS") == 3
    assert len(m.assessments) == 3


def test_settle_needs_the_settle_time_in_band_and_restarts_when_the_tunnel_leaves_it():
    # the band on the latest reading (settle_average_s 0; the averaged band: test_settle_average.py)
    plan = small_plan("tunnel.settle_time_s=2", "tunnel.settle_average_s=0")
    m = ProcedureMachine(plan)
    w = World(plan)
    # a gust: 9.5 m/s measured for 0.3 s while settling at 9.0
    drive(m, w, 600, stop=lambda mm: mm.state is S.SETTLE)
    t_settle = m._now / NS_PER_S
    w.overrides["tunnel_speed_m_s"] = (t_settle + 1.0, 9.5)
    drive_from = m._now
    k = 0
    while m.state is S.SETTLE:
        k += 1
        now = drive_from + k * 20_000_000
        if now / NS_PER_S > t_settle + 1.3:
            w.overrides.pop("tunnel_speed_m_s", None)
        w.apply(now, m.tick(now, w.obs(now)))
    t_excite = m._now / NS_PER_S
    assert t_excite - (t_settle + 1.3) == pytest.approx(2.0, abs=0.05)    # restarted after the gust
    assert any("settle restarted" in e.message for e in m.events)


def test_hold_repeats_a_step_whose_damping_is_uncertain_then_goes_on():
    plan = small_plan("acquisition.max_holds=1")
    m, w, cmds = run_machine(plan, World(plan, zeta_std=0.05))
    reqs = [x for x in all_commands(cmds) if isinstance(x, RequestAssessment)]
    assert [r.step_index for r in reqs] == [0, 0, 1, 1, 2, 2]
    decisions = [e.data["decision"] for e in m.events if e.kind is EventKind.DECISION]
    assert decisions == ["hold", "go"] * 3
    assert (S.ASSESS.value, S.EXCITE.value) in transitions(m)
    assert m.state is S.DONE


def test_stop_decision_when_the_next_step_passes_the_v_crit_margin():
    # predicted V_crit 9.8 m/s, margin -0.5: 9.5 is allowed, 10.0 is not (9.8 - 10.0 = -0.2 > -0.5 ... allowed);
    # with margin +0.0 the step 10.0 leaves -0.2 < 0: stop before it
    plan = small_plan("limits.margin_predicted_v_crit_m_s=0.0", "limits.margin_extrapolated_v_crit_m_s=null")
    m, w, cmds = run_machine(plan, World(plan, prediction=fake_prediction(9.8)))
    assert m.state is S.DONE and m.exit_code == 0
    assert [x.v_m_s for x in all_commands(cmds) if isinstance(x, SetTunnelSpeed)] == [9.0, 9.5]
    stop = [e for e in m.events if e.kind is EventKind.DECISION and e.data["decision"] == "stop"]
    assert len(stop) == 1 and "predicted V_crit 9.80" in stop[0].message


def test_operator_tap_prompts_and_waits_for_ack():
    plan = small_plan("acquisition.excitation.kind=operator_tap")
    w = World(plan)
    m = ProcedureMachine(plan)
    drive(m, w, 600, stop=lambda mm: mm.state is S.EXCITE)
    prompts = [c for _, c in w.commands if isinstance(c, Prompt)]
    assert len(prompts) == 1 and "Tap the pylon" in prompts[0].text
    t = m._now / NS_PER_S
    for k in range(1, 100):                       # nobody answers for 2 s: still exciting
        now = m._now + 20_000_000
        w.apply(now, m.tick(now, w.obs(now)))
    assert m.state is S.EXCITE
    w.operator.append((t + 2.5, "tapped"))        # an alias of ack
    drive(m, w, 600, stop=lambda mm: mm.state is S.ACQUIRE)
    assert m.state is S.ACQUIRE
    SEEN.update(transitions(m))


def test_operator_tap_prompt_times_out_to_ambient():
    plan = small_plan("acquisition.excitation.kind=operator_tap", "acquisition.excitation.prompt_timeout_s=3")
    m, w, _ = run_machine(plan)
    assert m.state is S.DONE
    assert sum("acquiring ambient" in e.message for e in m.events) == 3


def test_manual_tunnel_prompts_at_every_step_and_on_safe():
    plan = small_plan()
    w = World(plan)
    w.operator.append((12.0, "abort"))
    m, w, cmds = run_machine(plan, w, manual_tunnel=True)
    texts = [c.text for c in all_commands(cmds) if isinstance(c, Prompt)]
    assert any("Set the tunnel to 9.00 m/s" in t for t in texts)
    assert any(t.startswith("STOPPING: stop the tunnel now") for t in texts)


# ---------------------------------------------------------------------------------------- operator

@pytest.mark.parametrize("state", [S.SPIN_UP, S.SET_SPEED, S.SETTLE, S.EXCITE, S.ACQUIRE, S.ASSESS])
def test_pause_holds_the_rig_and_resume_returns_per_the_table(state):
    plan = small_plan()
    m = ProcedureMachine(plan)
    w = World(plan, assess_delay_ticks=5)
    drive(m, w, 600, stop=lambda mm: mm.state is state)
    t = m._now / NS_PER_S
    w.operator += [(t + 0.001, "pause"), (t + 5.0, "resume")]
    n_before = len(w.commands)
    drive_until = m._now
    for k in range(1, 200):          # 4 s paused
        now = drive_until + k * 20_000_000
        w.apply(now, m.tick(now, w.obs(now)))
    assert m.state is S.PAUSED
    new = [c for _, c in w.commands[n_before:]]
    assert not any(isinstance(c, (SetTunnelSpeed, SetRotorSpeed, MotorOff, TunnelStop, Excite)) for c in new), \
        "the rig holds its condition while paused"
    drive(m, w, 600, stop=lambda mm: mm.state is not S.PAUSED)
    assert (S.PAUSED.value, RESUME_TARGET[state].value) in transitions(m)
    drive(m, w, 600)
    assert m.state is S.DONE
    SEEN.update(transitions(m))
    ops = [e for e in m.events if e.kind is EventKind.OPERATOR]
    assert [e.data["word"] for e in ops] == ["pause", "resume"] and all(e.data["accepted"] for e in ops)


def test_resume_after_pause_in_acquire_takes_a_new_window():
    plan = small_plan()
    m = ProcedureMachine(plan)
    w = World(plan)
    drive(m, w, 600, stop=lambda mm: mm.state is S.ACQUIRE)
    t = m._now / NS_PER_S
    w.operator += [(t + 1.0, "pause"), (t + 3.0, "resume")]
    drive(m, w, 600)
    req0 = [c for _, c in w.commands if isinstance(c, RequestAssessment) and c.step_index == 0]
    assert len(req0) == 1 and req0[0].t0_ns / NS_PER_S > t + 3.0     # the window starts after the resume


@pytest.mark.parametrize("state", sorted(SKIPPABLE - {S.PAUSED}, key=lambda s: s.value))
def test_skip_goes_to_the_next_step(state):
    plan = small_plan()
    m = ProcedureMachine(plan)
    w = World(plan, assess_delay_ticks=3)
    drive(m, w, 600, stop=lambda mm: mm.state is state and mm.step_index == 0)
    w.operator.append((m._now / NS_PER_S, "skip"))
    drive(m, w, 600, stop=lambda mm: mm.step_index == 1)
    assert (state.value, S.SET_SPEED.value) in transitions(m) and m.step_index == 1
    drive(m, w, 600)
    SEEN.update(transitions(m))
    reqs = [c.step_index for _, c in w.commands if isinstance(c, RequestAssessment)]
    assert reqs.count(0) == (1 if state is S.ASSESS else 0) and reqs.count(1) == 1


@pytest.mark.parametrize("state", sorted(SKIPPABLE - {S.PAUSED}, key=lambda s: s.value))
def test_skip_of_the_last_step_spins_down(state):
    plan = small_plan()
    m = ProcedureMachine(plan)
    w = World(plan, assess_delay_ticks=3)
    drive(m, w, 600, stop=lambda mm: mm.state is state and mm.step_index == 2)
    w.operator.append((m._now / NS_PER_S, "skip"))
    drive(m, w, 600)
    SEEN.update(transitions(m))
    assert (state.value, S.SPIN_DOWN.value) in transitions(m) or state is S.ASSESS
    assert m.state is S.DONE


def test_skip_the_last_step_and_skip_while_paused():
    plan = small_plan()
    m = ProcedureMachine(plan)
    w = World(plan)
    drive(m, w, 600, stop=lambda mm: mm.state is S.SETTLE and mm.step_index == 2)
    t = m._now / NS_PER_S
    w.operator += [(t, "pause"), (t + 1, "skip")]
    drive(m, w, 600)
    assert (S.PAUSED.value, S.SPIN_DOWN.value) in transitions(m)
    assert m.state is S.DONE
    SEEN.update(transitions(m))
    # skipping while paused at step 0 goes to step 1
    m = ProcedureMachine(plan)
    w = World(plan)
    drive(m, w, 600, stop=lambda mm: mm.state is S.ACQUIRE)
    t = m._now / NS_PER_S
    w.operator += [(t, "pause"), (t + 1, "skip")]
    drive(m, w, 600, stop=lambda mm: mm.step_index == 1)
    assert (S.PAUSED.value, S.SET_SPEED.value) in transitions(m)
    drive(m, w, 600)
    SEEN.update(transitions(m))


@pytest.mark.parametrize("state", [S.IDLE, S.PREFLIGHT, S.SPIN_UP, S.SET_SPEED, S.SETTLE, S.EXCITE, S.ACQUIRE,
                                   S.ASSESS, S.PAUSED, S.SPIN_DOWN])
def test_abort_from_any_state_goes_safe_motor_first(state):
    plan = small_plan()
    m = ProcedureMachine(plan)
    w = World(plan, assess_delay_ticks=3, lag_s=1.0)
    if state is S.IDLE:
        w.operator.append((0.0, "abort"))
    elif state is S.PAUSED:
        drive(m, w, 600, stop=lambda mm: mm.state is S.SETTLE)
        w.operator.append((m._now / NS_PER_S, "pause"))
        drive(m, w, 600, stop=lambda mm: mm.state is S.PAUSED)
        w.operator.append((m._now / NS_PER_S + 0.5, "abort"))
    else:
        drive(m, w, 600, stop=lambda mm: mm.state is state)
        w.operator.append((m._now / NS_PER_S, "abort"))
    cmds = drive(m, w, 600)
    SEEN.update(transitions(m))
    assert m.state is S.SAFE and m.exit_code == ExitCode.ABORTED and m.outcome == "aborted"
    assert m.reason == "operator abort"
    safe_tick = next(cs for _, cs in cmds if any(isinstance(c, MotorOff) for c in cs))
    assert isinstance(safe_tick[0], MotorOff)
    assert any(isinstance(c, TunnelStop) for c in safe_tick)
    assert isinstance(all_commands(cmds)[-1], Finish)


def test_operator_words_rejected_where_they_do_not_apply():
    plan = small_plan()
    m = ProcedureMachine(plan)
    w = World(plan)
    w.operator += [(0.0, "pause"), (0.0, "resume"), (0.0, "launch"), (0.0, "skip"), (0.0, "ack")]
    drive(m, w, 0.1)
    rej = [e for e in m.events if e.kind is EventKind.OPERATOR and not e.data["accepted"]]
    assert len(rej) == 5
    assert "unknown command" in rej[2].message


# ---------------------------------------------------------------------------------------- failures

def test_preflight_waits_then_trips_with_every_problem_named():
    plan = small_plan()
    w = World(plan)
    w.recording_open = False
    w.overrides["devices_alive"] = (0.0, {"pwm": True, "tach": False, "accel": True, "tunnel": True})
    m, w, cmds = run_machine(plan, w)
    assert m.state is S.SAFE and m.trip.interlock == "preflight"
    assert "recording not open" in m.reason and "device 'tach' not alive" in m.reason
    t_trip = m.trip.t_ns / NS_PER_S
    assert t_trip == pytest.approx(plan.preflight_timeout_s, abs=0.05)
    assert not any(isinstance(c, SetRotorSpeed) for c in all_commands(cmds))


def test_preflight_fails_when_the_prediction_fails():
    plan = small_plan()
    w = World(plan)
    w.prediction_obj = None
    w.overrides["prediction_error"] = (0.0, "ModelError: flexible model not available")
    m, _, _ = run_machine(plan, w)
    assert m.state is S.SAFE and "prediction failed" in m.reason


def test_spin_up_timeout_trips():
    plan = small_plan("rotor.spin_up_timeout_s=5")
    w = World(plan, lag_s=100.0)                 # the rotor never gets there
    m, _, _ = run_machine(plan, w)
    assert m.trip.interlock == "spin_up_timeout" and "did not reach 2000" in m.reason


def test_settle_timeout_trips():
    plan = small_plan("tunnel.settle_timeout_s=10")
    w = World(plan)
    w.overrides["tunnel_speed_m_s"] = (0.0, 3.0)     # the tunnel is stuck at 3 m/s
    m, _, _ = run_machine(plan, w)
    assert m.trip.interlock == "settle_timeout" and "did not settle at 9 m/s" in m.reason


def test_spin_down_timeout_trips():
    plan = small_plan("safety.rest_timeout_s=5")
    w = World(plan)
    m = ProcedureMachine(plan)
    drive(m, w, 600, stop=lambda mm: mm.state is S.SPIN_DOWN)
    w.overrides["rpm"] = (m._now / NS_PER_S, 1500.0)     # windmilling, never stops
    w.overrides["tach_state"] = (m._now / NS_PER_S, "ok")
    drive(m, w, 600)
    SEEN.update(transitions(m))
    # issue 9: a rotor that never stops is never SAFE: the stop is reported UNSAFE_UNCONFIRMED
    assert m.state is S.UNSAFE_UNCONFIRMED and m.trip.interlock == "spin_down_timeout"
    assert m.exit_code == ExitCode.UNCONFIRMED and "1500 rpm" in m.rest_reason


def test_assessment_timeout_counts_as_a_failed_identification():
    plan = small_plan("safety.assess_timeout_s=2", "acquisition.max_holds=0")
    w = World(plan, assess_delay_ticks=10 ** 9)      # the analysis never answers
    m, _, _ = run_machine(plan, w)
    assert all("no assessment within 2 s" in a.error for a in m.assessments) and len(m.assessments) == 3
    # issue 9: three failed identifications in a row (acquisition.identification_failures_max) stop the
    # stepping up: the campaign does not go on on predictions alone (it used to end DONE here)
    assert m.state is S.SAFE and m.trip.interlock == "identification"
    assert "identification failed at 3 consecutive assessments" in m.reason


def test_failed_identifications_hold_the_step_when_the_plan_says_hold():
    plan = small_plan("safety.assess_timeout_s=2", "acquisition.max_holds=0",
                      "acquisition.identification_failures_max=2", "acquisition.on_identification_failure=hold")
    w = World(plan, assess_delay_ticks=10 ** 9)
    m, _, cmds = run_machine(plan, w, until_s=150.0)
    steps = [c.step_index for c in all_commands(cmds) if isinstance(c, RequestAssessment)]
    assert steps[:2] == [0, 1] and len(steps) >= 4 and set(steps[2:]) == {1}     # never past the second step
    holds = [e for e in m.events if e.kind is EventKind.DECISION and e.data["decision"] == "hold"]
    assert holds and all("not stepping up on predictions alone" in e.message for e in holds)


def test_safe_waits_for_rest_then_finishes_with_heartbeat_stopped_after_the_ramp():
    plan = small_plan()
    w = World(plan)
    w.operator.append((20.0, "abort"))
    m, w, cmds = run_machine(plan, w)
    t_off = next(t for t, cs in cmds if any(isinstance(c, MotorOff) for c in cs))
    t_hb = next(t for t, cs in cmds if any(isinstance(c, StopHeartbeat) for c in cs))
    assert (t_hb - t_off) / NS_PER_S == pytest.approx(plan.motor_ramp_down_s, abs=0.03)
    t_fin = next(t for t, cs in cmds if any(isinstance(c, Finish) for c in cs))
    assert t_fin >= t_hb


def test_runs_are_deterministic():
    def once():
        plan = small_plan()
        w = World(plan)
        w.operator += [(15.0, "pause"), (17.0, "resume")]
        m, _, _ = run_machine(plan, w)
        return [(e.t_ns, e.kind, e.message) for e in m.events]

    assert once() == once()


def test_every_event_has_time_kind_and_reason():
    plan = small_plan()
    w = World(plan)
    w.operator.append((12.0, "abort"))
    m, _, _ = run_machine(plan, w)
    kinds = {e.kind for e in m.events}
    assert {EventKind.TRANSITION, EventKind.COMMAND, EventKind.OPERATOR, EventKind.ASSESSMENT,
            EventKind.DECISION, EventKind.INTERLOCK} - kinds == {EventKind.INTERLOCK}
    for e in m.events:
        assert e.t_ns >= 0 and e.message
        if e.kind is EventKind.TRANSITION:
            assert e.data["reason"]
    ts = [e.t_ns for e in m.events]
    assert ts == sorted(ts)


# ------------------------------------------------------------------ issues 10, 11, 13: the campaign's phases

GROUND = {"ground_test": {"rotor_speeds_rpm": [0, 1000, 2000], "dwell_s": 4, "settle_time_s": 1}}
CHECKS = {"checklist": {"items": ["pylon clamp torqued", "exciter armed"], "timeout_s": 60}}
HOLDS = {"hold_points": {"above_fraction_of_v_crit": 0.0, "timeout_s": 20}}


def _updated(v_crit=11.0):
    from dataclasses import replace

    return replace(fake_prediction(v_crit), model="updated (test)", updated=True,
                   v_crit_interval_m_s=(v_crit - 0.4, v_crit + 0.4))


def drive_answering(m, w, until_s=900.0, delay_s=1.0, go_words=(), dt=0.02):
    """Drive the machine, answering every prompt that expects 'ack' with 'ack' and every hold point with the
    next of ``go_words`` ('go' once they run out; None: leave that hold point unanswered) after ``delay_s``."""
    words = list(go_words)
    step = int(round(dt * NS_PER_S))
    now = 0 if w.last_ns is None else w.last_ns + step
    while now <= until_s * NS_PER_S and not m.finished:
        cmds = m.tick(now, w.obs(now))
        w.apply(now, cmds)
        for c in cmds:
            if isinstance(c, Prompt) and c.expects in ("ack", "go"):
                word = (words.pop(0) if words else "go") if c.expects == "go" else "ack"
                if word:
                    w.operator.append((now / NS_PER_S + delay_s, word))
        now += step
    SEEN.update(transitions(m))
    return m


def test_checklist_ground_test_model_update_and_hold_points_in_one_campaign():
    plan = campaign_plan(CHECKS | GROUND | HOLDS)
    m = ProcedureMachine(plan)
    w = World(plan, updated_prediction=_updated(11.0))
    drive_answering(m, w)
    assert m.state is S.DONE and m.exit_code == 0
    seq = [s for _, s in transitions(m)]
    assert seq[:3] == ["PREFLIGHT", "CHECKLIST", "GROUND_TEST"]
    # the checklist: each item acknowledged and recorded, in order
    acks = [e for e in m.events if e.data.get("checklist_item")]
    assert [e.data["checklist_item"] for e in acks] == [1, 2] and acks[1].data["text"] == "exciter armed"
    # the ground test: tunnel never set, rotor 0 -> 1000 -> 2000 rpm, one window each, then the update
    c = [x for _, x in w.commands]
    i_update = next(i for i, x in enumerate(c) if isinstance(x, UpdateModel))
    assert not any(isinstance(x, SetTunnelSpeed) for x in c[:i_update])
    assert [x.rpm for x in c[:i_update] if isinstance(x, SetRotorSpeed)] == [1000.0, 2000.0]
    ground = [x for x in c[:i_update] if isinstance(x, RequestAssessment)]
    assert [(r.phase, r.rpm_set) for r in ground] == [("ground", 0.0), ("ground", 1000.0), ("ground", 2000.0)]
    upd = c[i_update]
    assert len(upd.assessments) == 3 and all(a.phase == "ground" for a in upd.assessments)
    # the updated model governs: the operator sees prior and updated V_crit and the reason
    assert m.prediction.updated and m.prior_prediction.v_crit_m_s == 11.4 and m.prediction.v_crit_m_s == 11.0
    model = [e for e in m.events if e.kind is EventKind.MODEL]
    assert len(model) == 1 and "11.40" in model[0].message and "11.00" in model[0].message
    assert "[10.60, 11.40]" in model[0].message and "the ground test moved the model" in model[0].message
    # a hold point before every tunnel speed, each showing the last step's numbers, and cleared by 'go'
    holds = [x for x in c if isinstance(x, Prompt) and x.expects == "go"]
    assert len(holds) == 3
    assert "no tunnel step assessed yet" in holds[0].text
    assert "backward 1.00±0.05 %" in holds[1].text and "margin" in holds[1].text and "model agrees" in holds[1].text
    assert [x.v_m_s for x in c if isinstance(x, SetTunnelSpeed)] == [9.0, 9.5, 10.0]
    # steps numbered in the order the run took them: 3 ground + 3 tunnel
    assert [st.phase for st in m.steps] == ["ground"] * 3 + ["tunnel"] * 3
    assert [st.index for st in m.steps] == list(range(6))


def test_hold_point_stop_ends_the_campaign_without_stepping_up():
    plan = campaign_plan(HOLDS)
    m = ProcedureMachine(plan)
    w = World(plan)
    drive_answering(m, w, go_words=["go", "stop"])
    assert m.state is S.DONE and m.exit_code == 0 and "no-go" in m.reason
    assert [x.v_m_s for _, x in w.commands if isinstance(x, SetTunnelSpeed)] == [9.0]
    assert (S.HOLD_POINT.value, S.SPIN_DOWN.value) in transitions(m)


def test_hold_point_timeout_keeps_the_speed_and_never_steps_up():
    plan = campaign_plan(HOLDS)
    m = ProcedureMachine(plan)
    w = World(plan)
    # the first hold (before 9 m/s, after the spin-up) and the second (before 9.5) go unanswered once
    drive_answering(m, w, go_words=[None, "go", None, "go"])
    assert m.state is S.DONE
    c = [(t, x) for t, x in w.commands]
    speeds = [x.v_m_s for _, x in c if isinstance(x, SetTunnelSpeed)]
    assert speeds == [9.0, 9.5, 10.0]                       # nothing stepped up without 'go'
    tr = transitions(m)
    assert (S.HOLD_POINT.value, S.HOLD_POINT.value) in tr   # no step yet: ask again, the tunnel off
    assert (S.HOLD_POINT.value, S.EXCITE.value) in tr       # at 9 m/s: acquire again at the same speed
    timeouts = [e for e in m.events if "no answer within 20 s" in e.message]
    assert len(timeouts) == 2 and "staying at 9 m/s" in timeouts[1].message
    # step 1 (9 m/s) was assessed twice: once before its hold point timed out, once after
    assert [a.step_index for a in m.assessments] == [0, 0, 1, 2]
    # the time between the 9 m/s set-point and the 9.5 one holds the timeout and a whole second window
    t9, t95 = [t for t, x in c if isinstance(x, SetTunnelSpeed)][:2]
    assert (t95 - t9) / NS_PER_S > 20 + plan.steps[0].dwell_s


def test_abort_at_a_hold_point_and_in_the_checklist_goes_safe():
    for sections, state in ((HOLDS, S.HOLD_POINT), (CHECKS, S.CHECKLIST)):
        plan = campaign_plan(sections)
        m = ProcedureMachine(plan)
        w = World(plan)
        drive(m, w, 600, stop=lambda mm: mm.state is state)
        w.operator.append((w.last_ns / NS_PER_S + 0.5, "abort"))
        drive(m, w, 600)
        SEEN.update(transitions(m))
        assert m.state is S.SAFE and m.exit_code == ExitCode.ABORTED, state
        assert (state.value, S.STOPPING.value) in transitions(m)


def test_checklist_not_acknowledged_trips_before_the_spin_up():
    plan = campaign_plan(CHECKS)
    m, w, cmds = run_machine(plan, World(plan))
    assert m.state is S.SAFE and m.trip.interlock == "checklist" and "1/2 (pylon clamp torqued)" in m.reason
    assert not any(isinstance(x, SetRotorSpeed) for x in all_commands(cmds))


def test_checklist_then_spin_up_without_a_ground_test():
    plan = campaign_plan(CHECKS)
    m = drive_answering(ProcedureMachine(plan), World(plan))
    assert m.state is S.DONE and (S.CHECKLIST.value, S.SPIN_UP.value) in transitions(m)
    assert "note" not in [e.kind.value for e in m.events]


def test_ground_test_starting_at_speed_spins_up_first_and_waits_for_the_tunnel_off():
    plan = campaign_plan({"ground_test": {"rotor_speeds_rpm": [1000, 2000], "dwell_s": 4, "settle_time_s": 1}})
    m = drive_answering(ProcedureMachine(plan), World(plan, updated_prediction=_updated()))
    assert m.state is S.DONE and (S.GROUND_TEST.value, S.SPIN_UP.value) in transitions(m)
    # the tunnel still running: the ground test waits for it, then trips
    plan = campaign_plan(GROUND, "tunnel.settle_timeout_s=5")
    w = World(plan)
    w.overrides["tunnel_speed_m_s"] = (0.0, 3.0)
    m, _, _ = run_machine(plan, w)
    assert m.state is not S.DONE and m.trip.interlock == "ground_test" and "3.00 m/s" in m.reason
    assert (S.GROUND_TEST.value, S.STOPPING.value) in transitions(m)


@pytest.mark.parametrize("policy", ["trip", "keep_prior"])
def test_a_failed_model_update_trips_or_keeps_the_prior_as_the_plan_says(policy):
    plan = campaign_plan({"ground_test": GROUND["ground_test"] | {"on_update_failure": policy}})
    m, w, _ = run_machine(plan, World(plan, update_error="the fit did not converge"))
    if policy == "trip":
        assert m.trip.interlock == "model_update" and "the fit did not converge" in m.reason
        assert (S.UPDATE_MODEL.value, S.STOPPING.value) in transitions(m)
    else:
        assert m.state is S.DONE and not m.prediction.updated and m.prior_prediction is None
        warn = [e for e in m.events if e.kind is EventKind.MODEL]
        assert len(warn) == 1 and "prior prediction stays" in warn[0].message
        assert (S.UPDATE_MODEL.value, S.SPIN_UP.value) in transitions(m)


def test_operator_note_is_recorded_with_its_step():
    plan = small_plan()
    w = World(plan)
    w.operator = [(5.0, "note gust at the tunnel inlet"), (6.0, "note")]
    m, _, _ = run_machine(plan, w)
    notes = [e for e in m.events if e.kind is EventKind.NOTE]
    assert len(notes) == 1 and notes[0].data["note"] == "gust at the tunnel inlet"
    assert notes[0].t_ns == 5 * NS_PER_S and "(step" in notes[0].message
    assert any("'note' rejected" in e.message for e in m.events)


def test_zz_every_transition_of_the_table_was_exercised():
    """Runs last in this module: the scenarios above together took every legal transition."""
    # the trips (every state -> SAFE by an interlock) are covered in test_interlocks.py; the
    # remaining ones must have been seen here
    if len(SEEN) < 10:
        pytest.skip("needs the other scenarios of this module to have run (run the whole file)")
    legal = {(a.value, b.value) for a, bs in TRANSITIONS.items() for b in bs}
    missing = legal - SEEN
    assert not missing, f"transitions never taken: {sorted(missing)}"


# ------------------------------------------------------------------ issue 9: SAFE means at rest

def _stopping(plan, **world_kw):
    w = World(plan, **world_kw)
    m = ProcedureMachine(plan)
    drive(m, w, 600, stop=lambda mm: mm.state is S.ACQUIRE)
    w.operator.append((m._now / NS_PER_S, "abort"))
    return m, w


@pytest.mark.parametrize("forced,why", [
    ({"rpm": None, "tach_state": "lost", "rpm_bound": None}, "rotor speed unknown"),      # a missing reading
    ({"tunnel_speed_m_s": None}, "tunnel speed unknown"),
    ({"tunnel_speed_m_s": 12.0}, "tunnel at 12.00 m/s"),                                   # a tunnel held high
    ({"rpm": None, "rpm_bound": 250.0}, "rotor at 250 rpm"),
    ({"pwm_output_off": False}, "output still on"),
])
def test_a_rig_not_proven_at_rest_is_unsafe_unconfirmed(forced, why):
    plan = small_plan("safety.rest_timeout_s=8")
    m, w = _stopping(plan)
    for k, v in forced.items():
        w.overrides[k] = (0.0, v)
    drive(m, w, 600)
    SEEN.update(transitions(m))
    assert m.state is S.UNSAFE_UNCONFIRMED and m.exit_code == ExitCode.UNCONFIRMED and m.outcome == "unconfirmed"
    assert why in m.rest_reason and "not confirmed at rest 8 s after the stop" in m.rest_reason
    fatal = [e for e in m.events if e.level.name == "FATAL"]
    assert fatal and "NOT confirmed at rest" in fatal[-1].message


def test_safe_comes_with_the_proof_and_its_time():
    plan = small_plan()
    m, w = _stopping(plan)
    drive(m, w, 600)
    assert m.state is S.SAFE and m.exit_code == ExitCode.ABORTED and "rotor at" not in m.rest_reason
    assert "(tachometer)" in m.rest_reason and "(pitot)" in m.rest_reason
    assert m.rest_ns > m.safe_since_ns


def test_a_second_signal_skips_the_ramp_and_a_third_stops_the_wait():
    plan = small_plan("safety.motor_ramp_down_s=2.0", "safety.rest_timeout_s=60")
    w = World(plan, lag_s=30.0)                                  # a rotor that takes long to stop
    m = ProcedureMachine(plan)
    drive(m, w, 600, stop=lambda mm: mm.state is S.SET_SPEED)
    t0 = m._now / NS_PER_S
    w.overrides["signals"] = (t0, 1)
    w.overrides["interrupted"] = (t0, True)
    cmds = drive(m, w, 600, stop=lambda mm: mm.state is S.STOPPING)
    w.overrides["signals"] = (t0 + 0.5, 2)
    cmds += drive(m, w, t0 + 1.0)
    t_off = next(t for t, cs in cmds if any(isinstance(c, MotorOff) for c in cs))
    t_hb = next(t for t, cs in cmds if any(isinstance(c, StopHeartbeat) for c in cs))
    assert (t_hb - t_off) / NS_PER_S == pytest.approx(0.5, abs=0.03)          # not the 2 s ramp
    w.overrides["signals"] = (t0 + 2.0, 3)
    drive(m, w, 600)
    assert m.state is S.UNSAFE_UNCONFIRMED and "third stop signal" in m.rest_reason


def test_a_stop_signal_ends_with_its_own_exit_code():
    plan = small_plan()
    w = World(plan)
    m = ProcedureMachine(plan)
    drive(m, w, 600, stop=lambda mm: mm.state is S.SETTLE)
    w.overrides["signals"] = (0.0, 1)
    w.overrides["signal_number"] = (0.0, 1)                     # SIGHUP: the terminal went away
    drive(m, w, 600)
    assert m.state is S.SAFE and m.exit_code == 129 and m.outcome == "interrupted" and "SIGHUP" in m.reason


def test_done_also_needs_the_rig_at_rest():
    plan = small_plan("safety.rest_timeout_s=6")
    w = World(plan)
    m = ProcedureMachine(plan)
    drive(m, w, 600, stop=lambda mm: mm.state is S.SPIN_DOWN)
    w.overrides["rpm_bound"] = (0.0, None)                      # the tach stops proving anything
    w.overrides["rpm"] = (0.0, None)
    w.overrides["tach_state"] = (0.0, "lost")
    drive(m, w, 600)
    assert m.state is S.UNSAFE_UNCONFIRMED and m.trip.interlock == "spin_down_timeout"


def test_a_ground_step_never_carries_a_v_crit_extrapolation():
    """Tunnel off, an assessor's extrapolation over the ground steps (V_crit 'at 0.2 m/s') must not arm the
    margin interlocks: the machine drops it from a ground assessment."""
    plan = campaign_plan(GROUND)
    m, w, _ = run_machine(plan, World(plan, v_crit_extrapolated=lambda v: 0.17, updated_prediction=_updated()))
    ground = [a for a in m.assessments if a.phase == "ground"]
    assert len(ground) == 3 and all(a.v_crit_extrapolated_m_s is None for a in ground)
    assert ground[0].rpm == 0.0
    # nothing tripped in the ground test; the tunnel steps began (the first one's own extrapolation, 0.17 m/s
    # here, then stops the campaign)
    assert m.assessments[3].phase == "tunnel" and any(isinstance(c, SetTunnelSpeed) for _, c in w.commands)
    assert m.trip is None or m.trip.t_ns > max(a.t1_ns for a in ground)
