"""The model-mismatch test (analysis.mismatch): significant in the std of the difference AND material
(0.5 % in frequency, 0.05 % in damping ratio); the prediction's own std counts; the prior thesis model's
7 % frequency error on the clamped tube is flagged, an updated model right to 0.2 % is not."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from whirlrig.analysis.mismatch import MIN_DAMPING, MIN_FREQUENCY_REL, diff_sigma, is_mismatch
from whirlrig.analysis.model_informed import ModelCurve
from whirlrig.analysis.step import assess_step
from whirlrig.procedures.commands import PredictedMode, PredictionSummary

Z = dict(damping_ratio=0.01, damping_std=0.0005, predicted_damping_ratio=0.01)


def _f(measured, std, predicted, **kw):
    return is_mismatch(measured, std, predicted, Z["damping_ratio"], Z["damping_std"], Z["predicted_damping_ratio"], **kw)


def test_frequency_significant_and_material():
    assert MIN_FREQUENCY_REL == 0.005 and MIN_DAMPING == 5e-4
    assert not _f(2.2441, 0.001, 2.2477)          # the main job's last step: 3.6 std, 0.16 %: not material
    assert not _f(2.2, 0.05, 2.25)                # 2.2 % off but 1 std: not significant
    assert _f(2.28, 0.001, 2.13)                  # the prior thesis model on the tube: 7 % and 150 std
    # the boundary: 0.6 % at 6 std is flagged, 0.4 % at 6 std is not
    assert _f(2.2 * 1.006, 0.0022, 2.2) and not _f(2.2 * 1.004, 0.00147, 2.2)


def test_the_predictions_own_std_enters_the_difference():
    assert _f(2.30, 0.002, 2.25)                                      # 25 std of the measurement alone
    assert not _f(2.30, 0.002, 2.25, predicted_frequency_std_hz=0.02)  # 2.5 std of the difference
    assert diff_sigma(2.30, 0.002, 2.25, 0.02) == pytest.approx(0.05 / math.hypot(0.002, 0.02))
    assert math.isnan(diff_sigma(2.30, None, 2.25)) and math.isnan(diff_sigma(2.30, 0.002, None))


def test_damping_significant_and_material():
    def z(m, s, p, **kw):
        return is_mismatch(2.2, 0.001, 2.2, m, s, p, **kw)
    assert z(0.0020, 0.0001, 0.0030)             # 10 std and 0.1 %
    assert not z(0.0020, 0.0001, 0.0023)         # 3 std, 0.03 %: not material
    assert not z(0.0020, 0.0004, 0.0030)         # 2.5 std: not significant
    assert z(-0.002, 0.0003, 0.003)              # a growing mode where a stable one was predicted


def test_a_step_compares_in_the_std_of_the_difference():
    """assess_step on a free decay (backward 2.2 Hz): a curve 2 % high in frequency is a mismatch without
    its own std and none with a 2 % std; the check carries the prediction's std."""
    from whirlrig.analysis.simulate import Forcing, LinearPylon, Tap, simulate

    rec = simulate(LinearPylon.whirl((2.2, 0.008), (3.9, 0.03)), kind="acceleration", fs_hz=200, duration_s=30,
                   forcing=Forcing(0, "none"), taps=[Tap(1.0, (0.004, 0.004))], snr_db=30, seed=1)
    v = np.arange(6.0, 14.01, 0.5)

    def curves(std):
        fs = None if std is None else np.full(v.size, std)
        return {"backward": ModelCurve(v, np.full(v.size, 2.2 * 1.02), np.full(v.size, 0.008), fs, np.full(v.size, 1e-4)),
                "forward": ModelCurve(v, np.full(v.size, 3.9), np.full(v.size, 0.03))}

    a = assess_step(rec.t_s, rec.signals, speed_m_s=9.0, rpm=2000.0, prediction=curves(None), taps_s=[1.0])
    assert a.check("backward").mismatch and a.check("backward").predicted_frequency_std_hz is None
    a = assess_step(rec.t_s, rec.signals, speed_m_s=9.0, rpm=2000.0, prediction=curves(0.044), taps_s=[1.0])
    b = a.check("backward")
    assert not b.mismatch and b.predicted_frequency_std_hz == pytest.approx(0.044)
    assert abs(b.frequency_diff_sigma) < 3 and b.to_dict()["predicted_damping_std"] == pytest.approx(1e-4)


def test_a_summarys_mode_stds_survive_json():
    v = np.array([7.0, 8.0, 9.0])
    m = PredictedMode("backward", v, np.array([2.2, 2.19, 2.18]), np.array([0.02, 0.015, 0.01]),
                      np.array([0.001, np.nan, 0.001]), np.array([1e-4, 1e-4, 1e-4]))
    s = PredictionSummary(2000.0, 12.0, "backward", (m, PredictedMode("forward", v, v, v)), updated=True)
    back = PredictionSummary.from_json(json.loads(json.dumps(s.to_json(), allow_nan=False)))
    b, f = back.mode("backward"), back.mode("forward")
    assert np.isnan(b.frequency_std_hz[1]) and b.frequency_std_hz[0] == 0.001 and b.damping_std[2] == 1e-4
    assert f.frequency_std_hz is None and f.damping_std is None
