"""A mode that grows into a limit cycle is identified from its growth phase (analysis/limit_cycle.py).

The V_crit coverage study's variants that missed ended on a step beyond V_crit where the twin's
backward mode grows until the twin's soft amplitude limit holds it (drivers/sim/whirl.py): one linear
fit of the whole window reported ~0 % damping, 5-18 std from the true small-amplitude damping.
"""

from __future__ import annotations

import numpy as np
import pytest

from whirlrig.analysis.identify import identify
from whirlrig.analysis.limit_cycle import GROWTH_END, find_limit_cycle

import twin_campaign as tc


def _tone(t, amplitude, f=2.2):
    return amplitude * np.cos(2 * np.pi * f * t)


def test_growth_into_a_plateau_is_a_limit_cycle_and_its_growth_phase_ends_below_the_plateau():
    fs, t = 50.0, np.arange(0, 30, 1 / 50.0)
    a = np.minimum(np.exp(0.1 * t), np.exp(1.0))                   # grows 10 s, then constant
    lc = find_limit_cycle(t, np.vstack([_tone(t, a), _tone(t, 0.5 * a)]), fs, 2.2)
    assert lc is not None and lc.rise > 2.0
    assert 10.0 + np.log(GROWTH_END) / 0.1 == pytest.approx(lc.growth_end_s, abs=0.5)
    assert lc.plateau_start_s == pytest.approx(10.0 + np.log(0.85) / 0.1, abs=0.5)


@pytest.mark.parametrize("envelope", [lambda t: np.exp(0.05 * t), lambda t: np.exp(-0.05 * t),
                                      lambda t: np.ones_like(t)], ids=["growth", "decay", "constant"])
def test_a_linear_envelope_is_no_limit_cycle(envelope):
    """Pure growth (no plateau), a decay into nothing and a constant line from the start (no growth
    into it) are not limit cycles."""
    fs, t = 50.0, np.arange(0, 30, 1 / 50.0)
    assert find_limit_cycle(t, _tone(t, envelope(t))[None, :], fs, 2.2) is None


def _true_backward_damping(rig, v_m_s):
    from whirlrig.base.device_schema import SIM_SCHEMA, settings
    from whirlrig.drivers.sim.twin import true_rig
    from whirlrig.predictions.model import build_model, rpm_to_rad_s
    from whirlrig.predictions.predict import predict

    sim = settings(SIM_SCHEMA, rig.sim)
    model = build_model(true_rig(rig, sim), flexible=bool(sim.flexible_blades))
    p = predict(model, np.array([v_m_s]), rpm_to_rad_s(2000.0), rpm=2000.0)
    return float(np.asarray(next(m for m in p.modes if m.name == "backward").damping_ratio)[0])


@pytest.fixture(scope="module")
def variant_17():
    """The study seed 2024's variant 17 (stiffness 1.017, damping 0.98, turbulence 2.2 x): true V_crit
    12.06 m/s; the tap windows at 11.5 m/s (stable) and 12.5 m/s (growing into the limit)."""
    from whirlrig.base.config import load_rig

    base = load_rig("flexible_pylon")
    v = tc.variants(20, 2024)[17]
    rig = tc.variant_rig(base, v)
    return rig, tc.nominal_prediction(base), list(tc.windows(rig, speeds=(11.5, 12.5), seed=v.seed))


def _identified(w, prediction):
    pred = [dict(frequency_hz=float(np.interp(w.v_m_s, m.v_m_s, m.frequency_hz)),
                 damping_ratio=float(np.interp(w.v_m_s, m.v_m_s, m.damping_ratio)), whirl=name)
            for name, m in prediction.items()]
    t, (p, y, r) = tc.uniform(w.t_s, (w.pitch, w.yaw, w.rpm_t))
    return identify(t, {"pitch_acc_rad_s2": p, "yaw_acc_rad_s2": y}, band_hz=tc.BAND_HZ, rpm=r, prediction=pred,
                    taps_s=[w.tap_s])


def test_the_twin_growing_into_its_amplitude_limit_gives_the_small_amplitude_damping(variant_17):
    rig, prediction, (_, beyond) = variant_17
    res = _identified(beyond, prediction)
    truth = _true_backward_damping(rig, beyond.v_m_s)
    b = res.backward
    assert truth < -0.004                                             # the twin really grows there
    assert "limit_cycle" in res.diagnostics
    assert any(w.startswith("limit cycle: the mode at") for w in res.warnings)
    assert b.damping_ratio + 3 * b.damping_ratio_std < 0             # a significant growing mode: the trip
    assert abs(b.damping_ratio - truth) <= 3 * b.damping_ratio_std, (b.damping_ratio, b.damping_ratio_std, truth)
    assert res.window_s[1] < beyond.t_s[-1] - 10.0                    # the plateau is not in the fitted window


def test_a_stable_step_of_the_same_twin_is_no_limit_cycle(variant_17):
    rig, prediction, (below, _) = variant_17
    res = _identified(below, prediction)
    truth = _true_backward_damping(rig, below.v_m_s)
    assert "limit_cycle" not in res.diagnostics and not any("limit cycle" in w for w in res.warnings)
    assert truth > 0 and abs(res.backward.damping_ratio - truth) <= 3 * res.backward.damping_ratio_std
