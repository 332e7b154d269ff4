"""calibrate_pylon's covariance is scaled by the reduced chi-square when the fit is worse than the stated
std (the Birge ratio) and not when it is better: the same data with the std stated half as large (residuals
twice their std, chi2 x4) get the covariance their residuals say, not a quarter of the honest one; with the
std stated twice as large (chi2 / 4 < 1) the covariance is four times the honest one, unscaled."""

from __future__ import annotations

import numpy as np
import pytest

from whirlrig.analysis.calibrate import GroundTestPoint, calibrate_pylon

RPMS = (0.0, 500.0, 1000.0, 1500.0, 2000.0, 2500.0)


def _model(p, rpm):
    """Two modes a stiffness k and a gyroscopic coefficient g move: f = sqrt(k) -+ g rpm / 1000."""
    f0 = float(np.sqrt(p["k"]))
    return [{"whirl": "backward", "frequency_hz": f0 - p["g"] * rpm / 1000.0, "damping_ratio": 0.01},
            {"whirl": "forward", "frequency_hz": f0 + p["g"] * rpm / 1000.0, "damping_ratio": 0.01}]


def _points(noise_std, stated_std):
    rng = np.random.default_rng(11)
    pts = []
    for rpm in RPMS:
        modes = [dict(m, frequency_hz=m["frequency_hz"] + noise_std * rng.standard_normal(), frequency_std_hz=stated_std)
                 for m in _model({"k": 9.0, "g": 0.4}, rpm)]
        pts.append(GroundTestPoint(rpm, tuple(modes)))
    return pts


def _fit(noise_std, stated_std):
    return calibrate_pylon(_points(noise_std, stated_std), _model, {"k": 8.0, "g": 0.3}, fit_damping=False,
                           frequency_floor_rel=1e-6)


def test_the_covariance_follows_the_residuals_when_the_stated_std_is_too_small():
    honest = _fit(0.01, 0.01)
    small = _fit(0.01, 0.005)        # residuals twice the stated std: chi2 x4, the covariance scaled back by it
    assert honest.reduced_chi2 < 1.0 < small.reduced_chi2
    assert small.reduced_chi2 == pytest.approx(4 * honest.reduced_chi2, rel=1e-6)
    # unscaled it would be a quarter of the honest covariance; scaled by chi2 it is the honest one x its own chi2
    assert small.covariance == pytest.approx(honest.reduced_chi2 * honest.covariance, rel=1e-5)
    assert small.params_std["k"] == pytest.approx(np.sqrt(honest.reduced_chi2) * honest.params_std["k"], rel=1e-5)
    # std stated twice as large as the residuals say: a better-than-stated fit keeps its (larger) covariance
    large = _fit(0.01, 0.02)
    assert large.reduced_chi2 < 1.0
    assert large.covariance == pytest.approx(4 * honest.covariance, rel=1e-5)
