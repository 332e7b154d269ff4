"""The test plan: schema, loading, ranges and lists, per-step overrides, clear errors."""

from __future__ import annotations

import copy

import pytest

from whirlrig.procedures.plan import StepRule, load_plan, plan_from_dict
from whirlrig.base.config import load_rig, load_yaml
from whirlrig.base.errors import ConfigError
from whirlrig.procedures.plan import plan_path


@pytest.fixture(scope="module")
def raw():
    return load_yaml(plan_path("demonstrator"))


def test_demonstrator_plan_is_the_thesis_campaign():
    plan = load_plan("demonstrator")
    assert plan.rotor_speed_rpm == 2000.0                                     # Chapter 4
    assert plan.speeds_m_s == [7.0 + 0.5 * i for i in range(13)]              # 7 to 13 m/s (Section 4.3)
    assert plan.max_speed_m_s == 13.0
    assert all(s.excitation.kind == "sim_tap" and s.dwell_s == 30.0 for s in plan.steps)
    assert plan.limits.rpm_band_rpm == (1950.0, 2050.0) and plan.limits.overspeed_rpm == 2300.0
    assert plan.limits.margin_predicted_v_crit_m_s == -0.3     # -0.5 before the ground test updated the model
    assert plan.limits.damping_reset_ratio == pytest.approx(0.004)           # default: min + 0.2 %
    assert plan.tick_s == 0.02
    assert plan.to_dict()["name"] == "demonstrator"


def test_rotor_speed_from_the_rig_when_null(raw):
    d = copy.deepcopy(raw)
    d["rotor"]["speed_rpm"] = None
    rig = load_rig("flexible_pylon", ["operating.rotor_speed_rpm=2010"])
    assert plan_from_dict(d, "p.yaml", rig=rig).rotor_speed_rpm == 2010.0
    with pytest.raises(ConfigError, match="rotor.speed_rpm"):
        plan_from_dict(d, "p.yaml")


def test_steps_as_a_list_with_per_step_overrides(raw):
    d = copy.deepcopy(raw)
    d["tunnel"]["steps"] = {"speeds_m_s": [8.0, 10.0, 11.0]}
    d["steps"] = [{"v_m_s": 11.0, "dwell_s": 60.0, "excitation": {"kind": "operator_tap", "taps": 2,
                                                                  "interval_s": 20.0}},
                  {"v_m_s": 8.0, "settle_time_s": 1.0}]
    plan = plan_from_dict(d, "p.yaml")
    s8, s10, s11 = plan.steps
    assert (s8.v_m_s, s8.settle_time_s, s8.dwell_s) == (8.0, 1.0, 30.0)
    assert s10.excitation.kind == "sim_tap" and s10.settle_time_s == 5.0
    assert (s11.dwell_s, s11.excitation.kind, s11.excitation.taps, s11.excitation.interval_s) == (60.0, "operator_tap", 2, 20.0)
    assert s11.excitation.impulse_N_m_s == s10.excitation.impulse_N_m_s          # not named: the plan's


def test_command_line_overrides_name_the_plan_keys():
    plan = load_plan("demonstrator", ["limits.min_damping_ratio=0.003", "tunnel.steps.range.step_m_s=1.0"])
    assert plan.limits.min_damping_ratio == 0.003 and plan.speeds_m_s == [7.0, 8.0, 9.0, 10.0, 11.0, 12.0, 13.0]
    with pytest.raises(ConfigError) as err:
        load_plan("demonstrator", ["limits.accel_peak_rad_s2=-3"])
    msg = str(err.value)
    assert "limits.accel_peak_rad_s2" in msg and "positive" in msg and "-3" in msg and "plan.limits" in msg


@pytest.mark.parametrize("edit,key,words", [
    (lambda d: d["tunnel"]["steps"].update(speeds_m_s=[7.0]), "tunnel.steps", "exactly one of"),
    (lambda d: d["tunnel"]["steps"].pop("range"), "tunnel.steps", "exactly one of"),
    (lambda d: d["limits"].update(rpm_band_rpm=[2100, 2200]), "limits.rpm_band_rpm", "containing the rotor speed"),
    (lambda d: d["limits"].update(overspeed_rpm=2040), "limits.overspeed_rpm", "above the rpm band"),
    (lambda d: d["limits"].update(accel_peak_rad_s2=1.0), "limits.accel_peak_rad_s2", "a peak >= accel_rms"),
    (lambda d: d["rotor"].update(tolerance_rpm=80), "rotor.tolerance_rpm", "inside the rpm band"),
    (lambda d: d["acquisition"]["excitation"].update(kind="hammer"), "acquisition.excitation.kind", "one of"),
    (lambda d: d["limits"].update(accel_rms_rad_s=4), "limits.accel_rms_rad_s", "did you mean 'accel_rms_rad_s2'"),
    (lambda d: d.update(steps=[{"v_m_s": 7.25}]), "steps[0].v_m_s", "one of the tunnel steps"),
    (lambda d: d["tunnel"]["steps"]["range"].update(stop_m_s=5.0), "tunnel.steps.range.stop_m_s", "start_m_s"),
    (lambda d: d["acquisition"]["excitation"].update(taps=3, interval_s=15.0), "acquisition.excitation.interval_s",
     "fit in the dwell"),
    (lambda d: d["limits"].update(min_damping_ratio=0.5), "limits.min_damping_ratio", "in [-0.05, 0.2]"),
])
def test_bad_plans_name_file_key_and_expectation(raw, edit, key, words):
    d = copy.deepcopy(raw)
    edit(d)
    with pytest.raises(ConfigError) as err:
        plan_from_dict(d, "my_plan.yaml")
    assert err.value.file.startswith("my_plan.yaml") and err.value.key == key
    assert words in str(err.value)


def test_steps_beyond_the_rigs_operating_range_are_refused(raw):
    rig = load_rig("flexible_pylon", ["operating.free_stream_max_m_s=12.0"])
    with pytest.raises(ConfigError) as err:
        plan_from_dict(copy.deepcopy(raw), "p.yaml", rig=rig)
    assert err.value.key == "tunnel.steps[11]" and "operating range" in str(err.value)


def test_unknown_plan_file():
    with pytest.raises(ConfigError, match=r"test plan YAML file or a packaged name \(demonstrator\)"):
        load_plan("no_such_plan")


# ------------------------------------------------------------------ issue 9: safety keys with physical bounds

@pytest.mark.parametrize("override,key,words", [
    ("safety.tick_s=1e-9", "safety.tick_s", "in [0.005, 0.1]"),                 # used to hang the loop
    ("safety.motor_ramp_down_s=1e6", "safety.motor_ramp_down_s", "in [0, 2]"),      # used to drive for 2900 s
    ("limits.overspeed_rpm=1e12", "limits.overspeed_rpm", "in [300, 12000]"),            # used to switch it off
    ("limits.accel_peak_rad_s2=1e300", "limits.accel_peak_rad_s2", "in [0.01, 50]"),
    ("limits.overspeed_rpm=3000", "limits.overspeed_rpm", "within 1.25 x the rotor speed"),
    ("safety.stopped_rpm=300", "safety.stopped_rpm", "in [5, 120]"),
    ("safety.rest_timeout_s=1", "safety.rest_timeout_s", "in [5, 600]"),
    ("limits.margin_predicted_v_crit_m_s=-50", "limits.margin_predicted_v_crit_m_s", "in [-2, 10]"),
    ("acquisition.method=erra", "acquisition.method", "did you mean 'era'"),     # used to fail 19 assessments
    ("acquisition.on_identification_failure=hols", "acquisition.on_identification_failure",
     "did you mean 'hold'"),
    ("interlocks.overspeeed.enabled=false", "interlocks.overspeeed", "did you mean 'overspeed'"),
])
def test_safety_keys_have_bounds_and_enumerations_say_did_you_mean(override, key, words):
    with pytest.raises(ConfigError) as err:
        load_plan("demonstrator", [override])
    assert err.value.key == key and words in str(err.value), str(err.value)


def test_the_safety_defaults_come_from_physics():
    plan = load_plan("demonstrator")
    assert plan.stopped_rpm == 60.0 and plan.rest_tunnel_m_s == 1.0 and plan.motor_ramp_down_s == 0.0
    assert plan.identification_failures_max == 3 and plan.on_identification_failure == "trip"
    assert plan.disabled_interlocks == ()


def test_an_interlock_is_switched_off_only_explicitly():
    from whirlrig.procedures.interlocks import default_interlocks

    plan = load_plan("demonstrator", ["interlocks.overspeed.enabled=false"])
    assert plan.disabled_interlocks == ("overspeed",)
    assert "overspeed" not in [lk.name for lk in default_interlocks(plan)]
    with pytest.raises(ConfigError, match="interlocks.interrupt"):      # the stop signal cannot be switched off
        load_plan("demonstrator", ["interlocks.interrupt.enabled=false"])


def test_the_default_plan_starts_with_its_ground_test_and_can_skip_it():
    p = load_plan("demonstrator")
    assert [(s.phase, s.rpm, s.v_m_s) for s in p.ground_steps] == [("ground", r, 0.0) for r in (0, 1000, 1500, 2000)]
    assert p.ground_test.update_model and p.ground_test.on_update_failure == "trip"
    assert p.hold_points is None and p.checklist == () and p.step_rule == StepRule(0.5, 0.2)
    assert p.max_dwell_s == 30.0 * (1 + p.max_holds)
    q = load_plan("demonstrator", ["ground_test.enabled=false"])
    assert q.ground_steps == () and q.ground_test is None


@pytest.mark.parametrize("override,key,words", [
    ("ground_test.rotor_speeds_rpm=[0]", "ground_test.rotor_speeds_rpm", "at least two rotor speeds"),
    ("ground_test.rotor_speeds_rpm=[0,0]", "ground_test.rotor_speeds_rpm", "one of them turning"),
    ("ground_test.rotor_speeds_rpm=[0,2280]", "ground_test.rotor_speeds_rpm[1]", "below the overspeed limit"),
    ("ground_test.on_update_failure=ignore", "ground_test.on_update_failure", "keep_prior"),
    ("hold_points.above_fraction_of_v_crit=2", "hold_points.above_fraction_of_v_crit", "1.5"),
    ("tunnel.step_rule.fraction_of_margin=0", "tunnel.step_rule.fraction_of_margin", "0.05"),
    ("acquisition.undecided_std_fraction=0.01", "acquisition.undecided_std_fraction", "0.1"),
    ("limits.damping_confidence=0.9999", "limits.damping_confidence", "0.999"),
    ("acquisition.on_undecided=maybe", "acquisition.on_undecided", "stop"),
    ("acquisition.excitation.max_response_fraction=1.5", "acquisition.excitation.max_response_fraction", "1"),
])
def test_bad_campaign_keys_name_the_key_and_the_range(override, key, words):
    with pytest.raises(ConfigError) as err:
        load_plan("demonstrator", [override])
    assert key in str(err.value) and words in str(err.value), str(err.value)
