"""Model-informed V_crit extrapolation: exact on the model's family, intervals that mean what they say.

The curves are the predictions of the demonstrator's nominal rig and of twin truths that differ
from it (pylon stiffness 0.9-1.1, damping 0.6-1.5 times nominal): the family
``sigma = a + b s(V)`` is the extrapolation's assumption, the truths test it.
"""

import math

import numpy as np
import pytest

from whirlrig.analysis.extrapolate import StepModes, extrapolate_flutter
from whirlrig.analysis.model_informed import ModelCurve, frequency_outliers, model_informed_fit

SPEEDS = np.arange(7.0, 11.51, 0.5)


@pytest.fixture(scope="module")
def curves():
    """Backward-mode curves: nominal, and truths with (stiffness, damping) scales."""
    from whirlrig.base.config import load_rig
    from whirlrig.base.device_schema import SIM_SCHEMA, settings
    from whirlrig.drivers.sim.twin import true_rig
    from whirlrig.predictions.model import build_model, rpm_to_rad_s
    from whirlrig.predictions.predict import predict

    rig = load_rig("flexible_pylon")
    out = {}
    for ks, cs in [(1.0, 1.0), (0.9, 1.5), (1.1, 0.6), (1.0, 1.5), (1.1, 1.0)]:
        sim = dict(rig.sim or {})
        sim.update(stiffness_scale=ks, damping_scale=cs)
        truth = true_rig(rig, settings(SIM_SCHEMA, sim))
        p = predict(build_model(truth, flexible=False), np.arange(6.0, 14.01, 0.2), rpm_to_rad_s(2000), rpm=2000)
        b = next(m for m in p.modes if m.name == "backward")
        out[(ks, cs)] = (ModelCurve(b.v_m_s, b.frequency_hz, b.damping_ratio), float(p.v_crit_m_s))
    return out


def _steps(curve, v_crit, zeta_std, rng=None):
    """Steps up to 0.3 m/s below V_crit measured on ``curve`` with this damping std."""
    v = SPEEDS[SPEEDS < v_crit - 0.3]
    out = []
    for x in v:
        f, z = float(curve.frequency_at(x)), float(curve.damping_at(x))
        if rng is not None:
            z += zeta_std * rng.standard_normal()
        out.append(StepModes(float(x), 2000.0, dict(frequency_hz=f, damping_ratio=z, frequency_std_hz=1e-3,
                                                     damping_ratio_std=zeta_std)))
    return out


def test_noise_free_steps_of_the_twin_truths(curves):
    """The nominal model's curve, shifted and scaled, finds each truth's V_crit within 0.06 m/s;
    the straight line in V misses by up to about 1 m/s (damping 1.5 times nominal)."""
    nominal = curves[(1.0, 1.0)][0]
    errs, line = [], []
    for key, (curve, vc) in curves.items():
        ex = extrapolate_flutter(_steps(curve, vc, 1e-5), prediction=nominal, n_bootstrap=100)
        assert ex.method == "model_informed"
        errs.append(ex.v_crit_m_s - vc)
        line.append(ex.decay_rate.v_crit_m_s - vc)
    print("model-informed errors", np.round(errs, 3), "straight line", np.round(line, 2))
    assert max(abs(e) for e in errs) < 0.06
    assert max(abs(e) for e in line) > 0.5


def test_interval_coverage_on_noisy_steps(curves):
    """200 campaigns per truth with 0.15 % damping noise per step (a good tap's std near flutter).
    On the model's own family (the nominal curve itself) Fieller's 90 % interval alone covers the
    truth 85-95 % of the time; with the shape-error allowance of 0.05 m/s the intervals cover every
    truth at least 85 % of the time (and the exact family more often than 90 %: the allowance is
    for the truths' shape error, which the family has not)."""
    from whirlrig.analysis.model_informed import decay_rate_and_std

    nominal = curves[(1.0, 1.0)][0]
    rng = np.random.default_rng(11)
    for key, (curve, vc) in curves.items():
        hit, bare, n = 0, 0, 200
        for _ in range(n):
            steps = _steps(curve, vc, 0.0015, rng)
            sig, sd = np.array([decay_rate_and_std(s.backward["frequency_hz"], s.backward["damping_ratio"], 1e-3,
                                                   0.0015) for s in steps]).T
            v = [s.speed_m_s for s in steps]
            lo, hi = model_informed_fit(v, sig, sd, nominal).interval_m_s
            hit += lo <= vc <= hi
            lo, hi = model_informed_fit(v, sig, sd, nominal, shape_error_m_s=0.0).interval_m_s
            bare += lo <= vc <= hi
        print(f"truth {key}: coverage {hit / n:.2f} (Fieller alone {bare / n:.2f})")
        if key == (1.0, 1.0):
            assert 0.85 <= bare / n <= 0.95
        assert 0.85 <= hit / n <= 0.995


def test_interval_is_open_above_when_the_data_do_not_exclude_no_crossing(curves):
    curve, vc = curves[(1.0, 1.5)]
    steps = _steps(curve, vc, 0.004)[:3]                  # three early steps, coarse damping
    ex = extrapolate_flutter(steps, prediction=curves[(1.0, 1.0)][0])
    assert math.isinf(ex.interval_m_s[1])
    assert ex.to_dict()["interval_m_s"][1] is None


def test_a_step_off_the_model_frequency_curve_is_left_out(curves):
    curve, vc = curves[(1.0, 1.0)]
    steps = _steps(curve, vc, 2e-4)
    bad = steps[-1]
    wrong = dict(bad.backward, frequency_hz=bad.backward["frequency_hz"] * 0.98, damping_ratio=-0.001)
    steps[-1] = StepModes(bad.speed_m_s, 2000.0, wrong)
    mask = frequency_outliers([s.speed_m_s for s in steps], [s.backward["frequency_hz"] for s in steps],
                              [1e-3] * len(steps), curve)
    assert mask.tolist() == [False] * (len(steps) - 1) + [True]
    ex = extrapolate_flutter(steps, prediction=curve)
    assert "left out" in ex.model_informed.note and ex.v_crit_m_s == pytest.approx(vc, abs=0.1)


def test_fieller_interval_and_validation(curves):
    curve, vc = curves[(1.0, 1.0)]
    v = SPEEDS[SPEEDS < vc]
    sig = curve.decay_rate_at(v)
    fit = model_informed_fit(v, sig, np.full(v.size, 1e-3), curve)
    assert fit.v_crit_m_s == pytest.approx(vc, abs=0.01) and fit.scale == pytest.approx(1.0, abs=1e-6)
    assert fit.interval_m_s[0] < fit.v_crit_m_s < fit.interval_m_s[1]
    with pytest.raises(ValueError, match="covariance"):
        model_informed_fit(v, sig, np.zeros(v.size), curve)
    with pytest.raises(ValueError, match="prediction"):
        extrapolate_flutter(_steps(curve, vc, 1e-3), method="model_informed")
    with pytest.raises(ValueError, match="at least 3"):
        ModelCurve(np.array([1.0, 2.0]), np.array([2.0, 2.0]), np.array([0.01, 0.01]))


def test_zimmerman_weissenburger_checks_it(curves):
    from whirlrig.base.config import load_rig
    from whirlrig.predictions.model import build_model, rpm_to_rad_s
    from whirlrig.predictions.predict import predict

    rig = load_rig("flexible_pylon")
    p = predict(build_model(rig, flexible=False), SPEEDS, rpm_to_rad_s(2000), rpm=2000)
    bw, fw = (next(m for m in p.modes if m.name == n) for n in ("backward", "forward"))
    steps = [StepModes(float(v), 2000.0,
                       dict(frequency_hz=float(bw.frequency_hz[i]), damping_ratio=float(bw.damping_ratio[i]),
                            frequency_std_hz=1e-3, damping_ratio_std=3e-4),
                       dict(frequency_hz=float(fw.frequency_hz[i]), damping_ratio=float(fw.damping_ratio[i]),
                            frequency_std_hz=2e-3, damping_ratio_std=1e-3))
             for i, v in enumerate(SPEEDS) if v < 11.2]
    ex = extrapolate_flutter(steps, prediction=curves[(1.0, 1.0)][0], n_bootstrap=200)
    assert ex.flutter_margin is not None and ex.margin_agrees is not None
    assert "Zimmerman-Weissenburger" in ex.message


def test_no_crossing_in_range_excludes_only_what_was_searched(curves):
    """Steps whose damping stays high and flat (the aerodynamics stiffer than the model: Theodorsen's lag
    on the twin, README "When the aerodynamics are wrong") admit no crossing up to the searched speed: the
    interval's lower end is that speed, not +inf (which said V_crit was excluded everywhere)."""
    curve, _ = curves[(1.0, 1.0)]
    steps = [StepModes(float(v), 2000.0, dict(frequency_hz=float(curve.frequency_at(v)), damping_ratio=0.02 + 0.0005 * i,
                                               frequency_std_hz=1e-3, damping_ratio_std=2e-4))
             for i, v in enumerate(SPEEDS)]
    ex = extrapolate_flutter(steps, prediction=curve, v_max_m_s=19.6)
    assert ex.v_crit_m_s is None and ex.method == "none" and "19.6" in ex.message
    lo, hi = ex.interval_m_s
    assert math.isfinite(lo) and lo <= 19.6 and math.isinf(hi)


def test_no_crossing_on_the_curve_but_the_independent_check_crosses_lower():
    """The model's curve admits no crossing up to 19.6 m/s while the Zimmerman-Weissenburger trend crosses
    at 15.37 m/s [15.02, 15.73] (the Theodorsen twin's recording, whose truth is 18.1 m/s): the lower end
    holds both answers (15.02), as an interval does when the two disagree; said in the message."""
    from whirlrig.analysis.extrapolate import TrendFit, _answer

    def fit(method, vc, iv):
        return TrendFit(method, vc, iv, "speed_m_s", (), (), (), (), 1.0, "")

    mi = fit("model_informed", None, (math.inf, math.inf))
    zw = fit("zimmerman_weissenburger", 15.37, (15.02, 15.73))
    ex = _answer("model_informed", None, zw, mi, 0.9, 19.6)
    assert ex.v_crit_m_s is None and ex.interval_m_s == (15.02, math.inf) and ex.margin_agrees is False
    assert "Zimmerman-Weissenburger disagrees: 15.37" in ex.message
    # a check crossing above what the curve excludes changes nothing
    ex = _answer("model_informed", None, fit("zimmerman_weissenburger", 25.0, (24.0, 26.0)), mi, 0.9, 19.6)
    assert ex.interval_m_s == (19.6, math.inf) and ex.margin_agrees is None
