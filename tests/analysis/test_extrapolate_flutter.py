"""Flutter-speed extrapolation against an analytic 2-DOF whirl model with a known V_crit.

Model (conftest.ModalWhirlModel): frequencies from I w^2 -+ J1 Omega w - K = 0,
the backward mode's aerodynamic damping falling linearly with V so that it
crosses zero at V_crit = 11.4 m/s (the thesis's value for the demonstrator).
Steps at 7-10 m/s; the extrapolated V_crit must be within 0.5 m/s.
"""

import math

import numpy as np
import pytest

from whirlrig.analysis.extrapolate import StepModes, extrapolate_flutter, flutter_margin
from whirlrig.analysis.identify import identify
from whirlrig.analysis.signals import SyntheticMode, free_decay

SPEEDS = (7.0, 8.0, 9.0, 10.0)


def test_flutter_margin_is_zero_on_the_boundary_and_positive_when_stable(modal_whirl_model):
    m = modal_whirl_model
    for v in (0.0, 5.0, 10.0):
        assert flutter_margin(*m.poles(v)) > 0
    assert abs(flutter_margin(*m.poles(m.v_crit_m_s))) < 1e-6 * flutter_margin(*m.poles(0.0))
    assert flutter_margin(*m.poles(12.5)) < 0
    # coefficient form against the Routh-Hurwitz determinant of the quartic
    l1, l2 = m.poles(8.0)
    a = np.poly([l1, np.conj(l1), l2, np.conj(l2)]).real
    A3, A2, A1, A0 = a[1:]
    assert flutter_margin(l1, l2) == pytest.approx((A1 * A2 * A3 - A1**2 - A0 * A3**2) / A3**2, rel=1e-10)


def test_noise_free_steps_give_v_crit(modal_whirl_model):
    steps = [StepModes.from_modes(v, 2000, modal_whirl_model.modes(v)) for v in SPEEDS]
    res = extrapolate_flutter(steps)
    assert res.decay_rate.v_crit_m_s == pytest.approx(11.4, abs=1e-6)   # sigma is exactly linear in V
    assert res.flutter_margin.v_crit_m_s == pytest.approx(11.4, abs=0.2)
    assert res.v_crit_m_s == pytest.approx(11.4, abs=0.2)
    assert res.method == "combined"


def test_steps_identified_from_synthetic_free_decays(modal_whirl_model):
    """End to end: at each step a 30 s tap record of the model's two whirl modes (20 dB), identified
    by ERA, tagged backward/forward, then extrapolated."""
    steps = []
    for i, v in enumerate(SPEEDS):
        modes = modal_whirl_model.modes(v)
        syn = [SyntheticMode(m["frequency_hz"], m["damping_ratio"], m["whirl"], amp, 0.5, 40.0 * i)
               for m, amp in zip(modes, (1.0, 0.6))]
        rec = free_decay(syn, seed=40 + i)
        res = identify(rec.t_s, rec.signals)
        assert res.backward is not None and res.forward is not None
        steps.append(StepModes.from_modes(v, 2000.0, res.modes))
    out = extrapolate_flutter(steps)
    true = modal_whirl_model.v_crit_m_s
    print(f"V_crit: combined {out.v_crit_m_s:.3f} {out.interval_m_s}, decay rate {out.decay_rate.v_crit_m_s:.3f}, "
          f"ZW {out.flutter_margin.v_crit_m_s:.3f} (true {true})")
    assert abs(out.v_crit_m_s - true) < 0.5
    assert abs(out.decay_rate.v_crit_m_s - true) < 0.5
    assert abs(out.flutter_margin.v_crit_m_s - true) < 0.5
    lo, hi = out.interval_m_s
    assert lo < out.v_crit_m_s < hi


def test_noisy_steps_interval_covers_the_truth(modal_whirl_model):
    """Steps with 3 % damping noise (an ambient-quality estimate is worse; a tap record better):
    the error stays within 0.5 m/s and the 90 % interval covers V_crit in most trials."""
    rng = np.random.default_rng(7)
    errs, covered = [], 0
    n = 12
    for _ in range(n):
        steps = []
        for v in SPEEDS:
            noisy = []
            for m in modal_whirl_model.modes(v):
                zs, fs = 0.03 * m["damping_ratio"] + 1e-4, 1e-3 * m["frequency_hz"]
                noisy.append(dict(m, frequency_hz=m["frequency_hz"] + fs * rng.standard_normal(),
                                  damping_ratio=m["damping_ratio"] + zs * rng.standard_normal(),
                                  frequency_std_hz=fs, damping_ratio_std=zs))
            steps.append(StepModes.from_modes(v, 2000, noisy))
        res = extrapolate_flutter(steps, n_bootstrap=300)
        errs.append(res.v_crit_m_s - 11.4)
        covered += res.interval_m_s[0] <= 11.4 <= res.interval_m_s[1]
    errs = np.abs(errs)
    print(f"noisy steps: |error| median {np.median(errs):.3f} worst {errs.max():.3f} m/s, covered {covered}/{n}")
    assert errs.max() < 0.5
    assert covered >= 0.6 * n


def test_stable_trend_gives_no_crossing_and_validation(modal_whirl_model):
    # a backward mode getting more damped with speed: no flutter predicted
    steps = [StepModes(v, 2000, dict(frequency_hz=2.2, damping_ratio=0.01 + 0.001 * v, damping_ratio_std=2e-4,
                                     frequency_std_hz=1e-3), None) for v in SPEEDS]
    res = extrapolate_flutter(steps)
    assert res.v_crit_m_s is None and res.method == "none" and res.flutter_margin is None
    assert "stable" in res.message
    # one step: nothing to extrapolate yet
    res = extrapolate_flutter(steps[:1])
    assert res.v_crit_m_s is None and "two steps" in res.message
    with pytest.raises(ValueError, match="method"):
        extrapolate_flutter(steps, method="linear")
    with pytest.raises(ValueError, match="confidence"):
        extrapolate_flutter(steps, confidence=1.5)
    with pytest.raises(ValueError, match=r"steps\[0\]"):
        extrapolate_flutter([dict(speed_m_s=7)])
    # deterministic
    steps = [StepModes.from_modes(v, 2000, modal_whirl_model.modes(v)) for v in SPEEDS]
    a = extrapolate_flutter(steps, seed=3)
    b = extrapolate_flutter(steps, seed=3)
    assert a.interval_m_s == b.interval_m_s
    assert math.isfinite(a.to_dict()["v_crit_m_s"])
