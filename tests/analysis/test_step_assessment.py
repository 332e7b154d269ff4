"""One step assessed: modes with damping and std, mismatch against the prediction, V_crit interval."""

import json

import numpy as np
import pytest

from whirlrig.analysis.model_informed import ModelCurve
from whirlrig.analysis.simulate import Forcing, LinearPylon, Lines, Tap, simulate
from whirlrig.analysis.step import assess_identified, assess_step


def _curve(f, z0, dz_dv):
    v = np.arange(6.0, 14.01, 0.5)
    return ModelCurve(v, np.full(v.size, f), z0 + dz_dv * (v - 6.0))


def _record(zb, seed=1):
    return simulate(LinearPylon.whirl((2.2, zb), (3.9, 0.03)), kind="acceleration", fs_hz=200, duration_s=30,
                    forcing=Forcing(0, "none"), taps=[Tap(1.0, (0.004, 0.004))], snr_db=30,
                    lines=Lines(rpm=2000.0, orders=((1, 0.3),)), seed=seed)


def test_a_step_and_its_mismatch_flag():
    # the model says 1.2 % at 9 m/s; the pylon has 0.8 %: a free decay's std is far below the difference
    prediction = {"backward": _curve(2.2, 0.018, -0.002), "forward": _curve(3.9, 0.03, 0.0)}
    rec = _record(0.008)
    a = assess_step(rec.t_s, rec.signals, speed_m_s=9.0, rpm=rec.rpm, prediction=prediction, taps_s=[1.0])
    b = a.check("backward")
    assert b.measured.damping_ratio == pytest.approx(0.008, abs=3e-4)
    assert b.predicted_damping_ratio == pytest.approx(0.012)
    assert b.mismatch and abs(b.damping_diff_sigma) > 3 and a.mismatch
    assert not a.check("forward").mismatch
    assert a.extrapolation is None and a.step_modes is not None       # one step: nothing to extrapolate yet
    d = json.loads(json.dumps(a.to_dict()))
    assert d["modes"][0]["whirl"] == "backward" and d["modes"][0]["damping_std"] > 0 and d["mismatch"] is True


def test_previous_steps_give_the_model_informed_interval():
    prediction = {"backward": _curve(2.2, 0.02, -0.0025), "forward": _curve(3.9, 0.03, 0.0)}   # V_crit 14 m/s
    previous = []
    for i, (v, zb) in enumerate(((7.0, 0.016), (8.0, 0.0135), (9.0, 0.011))):   # the rig: V_crit 13.4 m/s
        rec = _record(zb, seed=10 + i)
        a = assess_step(rec.t_s, rec.signals, speed_m_s=v, rpm=2000.0, prediction=prediction, previous=previous)
        previous.append(a.step_modes)
    ex = a.extrapolation
    assert ex is not None and ex.method == "model_informed"
    assert ex.interval_m_s[0] < 13.4 < ex.interval_m_s[1] and ex.v_crit_m_s == pytest.approx(13.4, abs=0.3)
    assert len(a.steps) == 3


def test_a_window_that_cannot_be_identified_is_an_error_not_an_exception():
    t = np.arange(2000) / 200.0
    a = assess_step(t, {"pitch": np.zeros(t.size), "yaw": np.zeros(t.size)}, speed_m_s=8.0, rpm=2000.0)
    assert a.identification is None and "constant" in a.error and a.step_modes is None
    assert assess_identified(None, speed_m_s=8.0, rpm=2000.0, error="x").checks[0].measured is None
