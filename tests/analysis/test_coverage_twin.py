"""The extrapolated V_crit's 90 % interval on 20 twin variants (issue 10): it covers the twin's true
V_crit in at least 17, and the median error is at most 0.2 m/s. The long study; the same campaigns
as ``benchmarks/vcrit_coverage.py`` (the variants of its ``STUDY_SEED``, not those of development)."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))


@pytest.mark.slow
def test_coverage_on_twenty_twin_variants():
    import vcrit_coverage as cov_study

    res = cov_study.study(20)
    for row in res["variants"]:
        print(f"k {row['stiffness_scale']:.3f} c {row['damping_scale']:.2f} turb {row['turbulence_scale']:.1f}: "
              f"true {row['v_crit_true_m_s']:.3f}, {row['v_crit_m_s']} {row['interval_m_s']} covered {row['covered']}")
    print(f"covered {res['covered']}/{res['n']}, median |error| {res['median_abs_error_m_s']:.3f} m/s "
          f"(straight line: {res['straight_line_covered']}/{res['n']}, {res['straight_line_median_abs_error_m_s']:.3f})")
    assert res["n"] == 20
    assert res["covered"] >= 17
    assert res["median_abs_error_m_s"] <= 0.2
