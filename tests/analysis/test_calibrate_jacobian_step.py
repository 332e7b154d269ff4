"""The ground-test fit's finite-difference Jacobian steps over the model's rounding (analysis/calibrate.py,
DIFF_STEP).

The beam model's frequencies come from an eigen-solution whose rounding moves them by 1e-10-2e-10 of
themselves (measured 2026-12-18: 2-5e-7 of a residual's std); at scipy's default step (sqrt(eps) ~ 1.5e-8)
that reads as a Jacobian 3-30 % wrong, and in the beam's clamp-tip valley the trust region collapsed at
costs up to 50 x the minimum while reporting convergence. Here a banana valley (b = a^2) with the same
rounding: the default step stops short of the minimum (cost 0.11 against 3e-5, with the trust region in
e-folds; far shorter with scipy's x_scale="jac"), the project's step reaches it.
"""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from whirlrig.analysis.calibrate import DIFF_STEP, GroundTestPoint, calibrate_pylon


def _rounding(*xs) -> float:
    """Deterministic pseudo-rounding of relative size 4e-10 (an eigen-solution's, above)."""
    h = hashlib.blake2b(np.array(xs, float).tobytes(), digest_size=8).digest()
    return (int.from_bytes(h, "little") / 2**64 - 0.5) * 4e-10


def _model(p, rpm):
    a, b = p["a"], p["b"]
    f1 = 3.0 + (b - a * a)                 # the valley b = a^2
    f2 = 2.0 + 0.05 * (1.0 - a)            # its floor, at a = 1
    return [{"whirl": "backward", "frequency_hz": f1 * (1 + _rounding(a, b, 1)), "damping_ratio": 0.01},
            {"whirl": "forward", "frequency_hz": f2 * (1 + _rounding(a, b, 2)), "damping_ratio": 0.01}]


def _points():
    return [GroundTestPoint(0.0, tuple({**m, "frequency_std_hz": 1e-3 * m["frequency_hz"], "damping_ratio_std": 1e-3}
                                       for m in _model({"a": 1.0, "b": 1.0}, 0.0)))]


def test_the_default_step_stalls_in_a_valley_with_rounding():
    r = calibrate_pylon(_points(), _model, {"a": 0.3, "b": 2.5}, fit_damping=False, diff_step=1.5e-8)
    assert r.cost > 0.05 and abs(r.params["a"] - 1.0) > 5e-3, (r.cost, r.params)


def test_the_projects_step_reaches_the_minimum():
    assert DIFF_STEP == pytest.approx(1e-5)
    r = calibrate_pylon(_points(), _model, {"a": 0.3, "b": 2.5}, fit_damping=False)
    assert r.cost < 1e-3
    assert r.params["a"] == pytest.approx(1.0, abs=2e-3) and r.params["b"] == pytest.approx(1.0, abs=4e-3)
