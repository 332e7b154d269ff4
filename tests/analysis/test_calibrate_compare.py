"""Calibration of pylon stiffness/damping to ground-test modes, and the measured-vs-predicted comparison."""

import math

import numpy as np
import pytest

from whirlrig.analysis.calibrate import GroundTestPoint, calibrate_pylon
from whirlrig.analysis.compare import compare_with_prediction
from whirlrig.analysis.extrapolate import StepModes
from whirlrig.analysis.identify import identify
from whirlrig.analysis.signals import SyntheticMode, free_decay

TRUE = dict(K_theta=6.3, K_psi=5.7, C_theta=0.011, C_psi=0.0085)
NOMINAL = dict(K_theta=6.01, K_psi=6.01, C_theta=0.01, C_psi=0.01)   # the rig file (Table 4.6)
RPMS = (0.0, 1000.0, 2000.0)


def test_calibration_recovers_stiffness_and_damping(matrix_whirl_model):
    """Ground test (no wind, rotor still then 1000 and 2000 rpm) of a pylon whose stiffness and
    damping differ from the rig file; 'measured' = exact modes + seeded noise of the size a tap test gives."""
    rng = np.random.default_rng(5)
    points = []
    for rpm in RPMS:
        modes = []
        for m in matrix_whirl_model.modes(TRUE, rpm):
            fs, zs = 2e-4 * m["frequency_hz"], 0.01 * m["damping_ratio"]
            modes.append(dict(m, frequency_hz=m["frequency_hz"] + fs * rng.standard_normal(),
                              damping_ratio=m["damping_ratio"] + zs * rng.standard_normal(),
                              frequency_std_hz=fs, damping_ratio_std=zs))
        points.append(GroundTestPoint(rpm, tuple(modes)))
    res = calibrate_pylon(points, matrix_whirl_model.modes, NOMINAL)
    assert res.success
    for k, v in TRUE.items():
        assert res.params[k] == pytest.approx(v, rel=0.03), k
        # the reported std is consistent with the error
        assert abs(res.params[k] - v) < 4 * res.params_std[k] + 1e-12, k
    assert res.reduced_chi2 < 4
    # predicted modes at the solution match the measurement
    for p, pred in zip(points, res.predicted):
        for m in p.modes:
            best = min(pred, key=lambda x: abs(x["frequency_hz"] - m["frequency_hz"]))
            assert best["frequency_hz"] == pytest.approx(m["frequency_hz"], rel=2e-3)


def test_calibration_from_identified_tap_records(matrix_whirl_model):
    """The same, with the ground-test modes identified by ERA from synthetic tap records on the pitch
    and yaw channels; only the stiffnesses are fitted (damping held at the rig file). At rest the
    pitch and yaw modes are told apart by their amplitude ratio R, so K_theta and K_psi are both
    observed."""
    points = []
    for i, rpm in enumerate(RPMS):
        syn = []
        for j, m in enumerate(matrix_whirl_model.modes(TRUE, rpm)):
            if rpm == 0:  # a pure pitch (R ~ 0) or pure yaw (R ~ 1) mode
                r = min(max(m["amplitude_ratio"], 0.01), 0.99)
                syn.append(SyntheticMode(m["frequency_hz"], m["damping_ratio"], "backward", (1 - r) / 0.5, r,
                                         40.0 * j))
            else:
                syn.append(SyntheticMode(m["frequency_hz"], m["damping_ratio"], m["whirl"], 1.0, 0.5, 40.0 * j))
        rec = free_decay(syn, seed=60 + i)
        res = identify(rec.t_s, rec.signals)
        assert len(res.modes) == 2
        points.append(GroundTestPoint(rpm, res.modes))
    assert sorted(m.amplitude_ratio < 0.2 for m in points[0].modes) == [False, True]
    res = calibrate_pylon(points, matrix_whirl_model.modes, NOMINAL, fit=["K_theta", "K_psi"], fit_damping=False)
    assert res.params["K_theta"] == pytest.approx(TRUE["K_theta"], rel=0.01)
    assert res.params["K_psi"] == pytest.approx(TRUE["K_psi"], rel=0.01)
    assert res.params["C_theta"] == NOMINAL["C_theta"] and res.params_std["C_theta"] == 0.0


def test_calibration_validation(matrix_whirl_model):
    pts = [GroundTestPoint(0.0, (dict(frequency_hz=3.0, damping_ratio=0.01),))]
    with pytest.raises(ValueError, match="x0"):
        calibrate_pylon(pts, matrix_whirl_model.modes, {})
    with pytest.raises(ValueError, match="not in x0"):
        calibrate_pylon(pts, matrix_whirl_model.modes, NOMINAL, fit=["K_roll"])
    with pytest.raises(ValueError, match="outside its bounds"):
        calibrate_pylon(pts, matrix_whirl_model.modes, NOMINAL, bounds={"K_theta": (7.0, 9.0)})
    with pytest.raises(ValueError, match="GroundTestPoint"):
        calibrate_pylon([dict(rpm=0)], matrix_whirl_model.modes, NOMINAL)
    with pytest.raises(ValueError, match="callable"):
        calibrate_pylon(pts, None, NOMINAL)


def test_compare_pairs_by_tag_then_by_frequency():
    measured = [dict(frequency_hz=1.95, damping_ratio=0.008, damping_ratio_std=0.0005, frequency_std_hz=0.002,
                     whirl="backward"),
                dict(frequency_hz=3.62, damping_ratio=0.02, damping_ratio_std=0.001, whirl="forward"),
                dict(frequency_hz=5.1, damping_ratio=0.03, whirl="unknown")]
    predicted = [dict(frequency_hz=3.7, damping_ratio=0.018, name="forward"),
                 dict(frequency_hz=1.9, damping_ratio=0.010, name="backward"),
                 dict(frequency_hz=12.0, damping_ratio=0.01)]
    c = compare_with_prediction(measured, predicted)
    b = c.by_whirl("backward")
    assert b.frequency_diff_hz == pytest.approx(0.05)
    assert b.damping_diff == pytest.approx(-0.002)
    assert b.damping_diff_sigma == pytest.approx(-4.0)
    assert b.frequency_diff_sigma == pytest.approx(25.0)
    assert c.by_whirl("forward").frequency_diff_rel == pytest.approx(3.62 / 3.7 - 1)
    assert len(c.unmatched_measured) == 1 and len(c.unmatched_predicted) == 1   # 5.1 vs 12 Hz: too far
    # untagged measured modes are paired by frequency; a StepModes works too
    c2 = compare_with_prediction([dict(frequency_hz=1.93, damping_ratio=0.009)], predicted)
    assert c2.pairs[0].whirl == "backward"
    step = StepModes(9.0, 2000, measured[0], measured[1])
    c3 = compare_with_prediction(step, predicted)
    assert {p.whirl for p in c3.pairs} == {"backward", "forward"}
    assert math.isnan(c3.by_whirl("forward").frequency_diff_sigma)
    assert c.to_dict()["pairs"][0]["whirl"] == "backward"
