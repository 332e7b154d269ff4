"""A worker builds geometry, polars and structural matrices once and reuses them; a point's result is the
same as predicting its rig from scratch (the cache only skips work, never changes the arithmetic)."""

import numpy as np
import pytest

from whirlrig.base.config import load_rig
from whirlrig.predictions.model import build_model, rpm_to_rad_s
from whirlrig.predictions.predict import predict
from whirlrig.rig.studies import ModelOptions, RigBase
from whirlrig.rig.studies.points import ModelCache, predict_point

OPTIONS = ModelOptions(rigid_blades=True, v_step_m_s=0.5)


@pytest.fixture(scope="module")
def base():
    return RigBase.load("flexible_pylon")


def fresh(values: dict, flexible=False):
    rig = load_rig("flexible_pylon", [f"{k}={v!r}" for k, v in values.items()])
    grid = OPTIONS.grid(rig)
    rpm = rig.operating.rotor_speed_rpm
    return predict(build_model(rig, flexible=flexible), grid, rpm_to_rad_s(rpm), rpm=rpm)


@pytest.mark.parametrize("key, values, builds", [
    ("pylon.length_m", (0.11, 0.12, 0.13), {"rotor": 1, "parts": 1, "model": 3}),
    ("operating.rotor_speed_rpm", (1900.0, 2000.0, 2100.0), {"rotor": 1, "parts": 1, "model": 1}),
    ("propeller.blade.chord_scale", (0.95, 1.0, 1.05), {"rotor": 1, "parts": 3, "model": 3}),
])
def test_built_once_per_worker_and_same_result(base, key, values, builds):
    cache = ModelCache()
    for v in values:
        got = predict_point(base, OPTIONS, {key: v}, cache)
        ref = fresh({key: v})
        assert got["v_crit_m_s"] == ref.v_crit_m_s
        assert got["rotor_speed_rpm"] == ref.rotor_speed_rpm
        assert got["f_backward_hz"] == ref.mode("backward").frequency_hz[0]
    assert dict(cache.builds) == builds             # the data files are read once (one unscaled rotor)


def test_flexible_model_reuses_the_blade_structure(base):
    cache = ModelCache()
    opts = ModelOptions(v_min_m_s=11.0, v_max_m_s=12.5, v_step_m_s=0.5)
    for k in (1.0e3, 1.1e3):
        got = predict_point(base, opts, {"pylon.material.young_Pa": 2.8e9 * k / 1e3}, cache)
    assert dict(cache.builds) == {"rotor": 1, "parts": 1, "model": 2}
    rig = load_rig("flexible_pylon", ["pylon.material.young_Pa=3.08e9"])
    ref = predict(build_model(rig), opts.grid(rig), rpm_to_rad_s(2000.0), rpm=2000.0)
    assert got["model"] == "flexible-blade"
    assert got["v_crit_m_s"] == pytest.approx(ref.v_crit_m_s, abs=1e-9)
    np.testing.assert_allclose(got["f_forward_hz"], ref.mode("forward").frequency_hz[0], atol=1e-12)
