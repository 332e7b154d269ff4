"""The coverage study's settling (``twin_campaign.windows``): the plan's settle taps a settled tunnel.

The study's history taps 8 s after each setpoint. From rest, with the twin tunnel's time constant of
4 s, the first step's tap comes with the tunnel 0.9 m/s short of 7 m/s (its 30 s window's mean reads
6.87 m/s while the decay, in its first seconds, sees about 6.1-6.5 m/s). ``settle="plan"`` waits as the
procedure waits: the pitot's 1 s mean within 0.15 m/s for 5 s.
"""

from __future__ import annotations

import pytest
import twin_campaign as tc


@pytest.fixture(scope="module")
def rig():
    from whirlrig.base.config import load_rig

    return tc.variant_rig(load_rig("flexible_pylon"), tc.Variant(1.0, 1.0, 1.0, 11))


def test_the_plan_settle_taps_the_first_step_with_the_tunnel_at_its_speed(rig):
    (w,) = list(tc.windows(rig, speeds=(7.0,), seed=11, settle="plan"))
    assert w.v_m_s == pytest.approx(7.0, abs=0.02)
    # 15 s spin-up, then the tunnel from rest: in the band (1 s mean) after ~15 s, then 5 s in it
    assert 15.0 + 15.0 <= w.tap_s <= 15.0 + 30.0


def test_the_fixed_settle_taps_the_first_step_short_of_its_speed(rig):
    (w,) = list(tc.windows(rig, speeds=(7.0,), seed=11))
    assert w.tap_s == pytest.approx(15.0 + tc.FIXED_SETTLE_S, abs=0.05)
    assert w.v_m_s < 6.95


def test_an_unknown_settle_is_refused(rig):
    with pytest.raises(ValueError, match="settle must be"):
        next(tc.windows(rig, speeds=(7.0,), seed=11, settle="wait"))


def test_the_study_settles_with_the_demonstrator_plan_s_figures():
    from whirlrig.procedures.plan import load_plan

    plan = load_plan("demonstrator")
    tunnel = [s for s in plan.steps if s.phase == "tunnel"]
    assert tc.SETTLE_BAND_M_S == plan.tunnel_tolerance_m_s
    assert tc.SETTLE_AVERAGE_S == plan.tunnel_settle_average_s
    assert tc.SETTLE_TIMEOUT_S == plan.settle_timeout_s
    assert tunnel and all(s.settle_time_s == tc.SETTLE_TIME_S for s in tunnel)
