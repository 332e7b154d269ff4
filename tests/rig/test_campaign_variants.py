"""The campaign's target on 8 twin variants (issue 11), as ``benchmarks/campaign_variants.py`` (its
``EVAL_SEED``, not a set the campaign was developed on): after the ground test the whirl frequencies within
3 %, the updated V_crit within 0.4 m/s and its 90 % interval covering in >= 7 of 8, and every campaign ending
SAFE before the true V_crit + 0.3 m/s or completing its plan."""

from __future__ import annotations

import pytest

from _scripts import load_script


def _bench():
    return load_script("benchmarks/campaign_variants.py")


@pytest.mark.slow
def test_campaign_on_eight_twin_variants_meets_the_targets():
    b = _bench()
    rows = [b.run_case(v) for v in b.variants(8)]
    s = b.summary(rows)
    assert s["updated"] == 8, [r["update_error"] for r in rows]
    assert s["max_frequency_error"] <= b.BOUND_FREQ, s
    assert s["max_abs_v_crit_error_m_s"] <= b.BOUND_V, s
    assert s["covered"] >= 7, s
    assert s["ended_well"] == 8, [(r["final_state"], r["highest_set_point_m_s"], r["v_crit_true_m_s"]) for r in rows]
