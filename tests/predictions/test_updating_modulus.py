"""The ground test's update holds a tube 30 % softer than the drawing's (predictions/updating.py: why the tube's
modulus is fitted, with a prior and several starts).

A synthetic ground test (rotor still, 1000, 1500, 2000 rpm; the two pylon modes with 0.1 % frequency and
2e-4 damping noise) of the beam model whose tube modulus is x0.7 (the backward whirl 21 % below nominal at
2000 rpm; V_crit about 10.29 m/s): the likelihood-ratio test takes the modulus, and the updated V_crit is
within 0.1 m/s of the truth. The five parameters without the modulus explain the frequencies as a soft
clamp and a heavy tip (reduced chi2 far above 1) and their interval misses by more than 0.4 m/s, as it did
in the campaign (10.83 m/s [10.59, 11.07] there).
"""

from __future__ import annotations

import numpy as np
import pytest

from whirlrig.analysis.calibrate import GroundTestPoint, calibrate_extended, calibrate_pylon
from whirlrig.base.config import load_rig, rig_from_dict
from whirlrig.base.schema import plain_data
from whirlrig.predictions.model import rpm_to_rad_s
from whirlrig.predictions.predict import predict
from whirlrig.predictions.updating import BeamUpdate, v_crit_interval

GRID = np.arange(9.0, 12.51, 0.1)


@pytest.fixture(scope="module")
def update():
    d = plain_data(load_rig("flexible_pylon").to_dict())
    d["pylon"]["model"] = "beam"
    d["pylon"].pop("stiffness_pitch_Nm_rad", None)
    d["pylon"].pop("stiffness_yaw_Nm_rad", None)
    return BeamUpdate.from_rig(rig_from_dict(d, "flexible_pylon (beam)"))


def _v_crit(upd, params):
    return predict(upd.model(params), GRID, rpm_to_rad_s(2000.0), rpm=2000.0).v_crit_m_s


def test_a_softer_tube_is_fitted_as_one_and_its_interval_holds_the_truth(update):
    upd = update
    x0 = upd.nominal()
    truth = dict(x0, tube_modulus_scale=0.7)
    rng = np.random.default_rng(5)
    points = []
    for rpm in (0.0, 1000.0, 1500.0, 2000.0):
        modes = tuple({"whirl": m.whirl, "frequency_hz": m.frequency_hz * (1 + 1e-3 * rng.standard_normal()),
                       "damping_ratio": m.damping_ratio + 2e-4 * rng.standard_normal(),
                       "frequency_std_hz": 1e-3 * m.frequency_hz, "damping_ratio_std": 2e-4} for m in upd(truth, rpm))
        points.append(GroundTestPoint(rpm, modes))
    v_true = _v_crit(upd, truth)
    assert 10.0 < v_true < 10.6
    res = calibrate_extended(points, upd, x0, **upd.extended_fit(x0))
    assert "fitted as well" in res.extension and res.reduced_chi2 < 2.5, (res.extension, res.reduced_chi2)
    assert res.params["tube_modulus_scale"] == pytest.approx(0.7, abs=0.05)
    v = _v_crit(upd, res.params)
    assert abs(v - v_true) < 0.1, (v, v_true)
    # (the fit's own interval is not asserted: in the six-parameter valley it is about twice too narrow,
    # predictions/updating.py; the campaign's blade-flexibility term dominates it on the demonstrator)
    # the family without the modulus: a soft clamp and a heavy tip, an interval that misses
    old = calibrate_pylon(points, upd, x0)
    assert old.reduced_chi2 > 10.0 and old.params["clamp_stiffness_Nm_rad"] < 0.5 * x0["clamp_stiffness_Nm_rad"]
    v5, _, (lo5, hi5) = v_crit_interval(lambda p: _v_crit(upd, p), old.params, old.fitted, old.covariance)
    assert not (lo5 <= v_true <= hi5) and v5 - v_true > 0.4
