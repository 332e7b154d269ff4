"""The updated V_crit's 90 % interval (predictions.updating): the fit's std and the named model-form terms in
quadrature, and the blade-flexibility term of the rigid-blade update, which equals the flexible- against the
rigid-blade V_crit of the same fitted beam."""

from __future__ import annotations

import math

import numpy as np
import pytest

from whirlrig.base.config import load_rig, rig_from_dict
from whirlrig.base.schema import plain_data
from whirlrig.predictions.model import build_model, rpm_to_rad_s
from whirlrig.predictions.predict import predict
from whirlrig.predictions.updating import BLADE_MODEL_FORM, BeamUpdate, total_sigma, v_crit_interval

Z90 = 1.6448536269514722


def test_model_form_terms_add_in_quadrature_and_an_unknown_term_gives_no_interval():
    assert total_sigma(0.03, {"a": 0.04}) == pytest.approx(0.05, rel=1e-12)
    assert total_sigma(0.03, {}) == pytest.approx(0.03, rel=1e-12)
    assert total_sigma(0.03, {"a": math.nan}) is None and total_sigma(None, {"a": 0.1}) is None
    # V = 10 + 2 a with std(a) = 0.01: the fit's sigma 0.02; with a 0.015 m/s term the interval is +-1.645 x 0.025
    cov = np.array([[1e-4]])
    v, s, (lo, hi) = v_crit_interval(lambda p: 10.0 + 2.0 * p["a"], {"a": 1.0}, ["a"], cov)
    assert v == pytest.approx(12.0) and s == pytest.approx(0.02, rel=1e-6) and hi - lo == pytest.approx(2 * Z90 * 0.02, rel=1e-6)
    v, s, (lo, hi) = v_crit_interval(lambda p: 10.0 + 2.0 * p["a"], {"a": 1.0}, ["a"], cov, model_form={"x": 0.015})
    assert s == pytest.approx(0.025, rel=1e-6) and (lo, hi) == pytest.approx((12.0 - Z90 * 0.025, 12.0 + Z90 * 0.025))
    assert v_crit_interval(lambda p: 10.0 + 2.0 * p["a"], {"a": 1.0}, ["a"], cov, model_form={"x": math.nan})[1:] == (None, None)


def _beam(overrides=()):
    return load_rig("flexible_pylon", ["pylon.model=beam", *overrides])


def test_the_blade_term_is_the_flexible_against_the_rigid_v_crit_of_the_fitted_beam():
    """Built independently: the rig file with the fitted beam's keys (``rig_values``, what ``rig.updated.yaml``
    holds), once with rigid and once with flexible blades."""
    rig = _beam()
    upd = BeamUpdate.from_rig(rig)
    params = dict(upd.nominal(), clamp_stiffness_Nm_rad=0.8 * upd.nominal()["clamp_stiffness_Nm_rad"],
                  tip_inertia_scale=1.1)
    grid = np.arange(10.0, 14.01, 0.25)

    def vc(model):
        return predict(model, grid, rpm_to_rad_s(2000.0), rpm=2000.0).v_crit_m_s

    terms = upd.model_form(params, vc)
    d = plain_data(rig.to_dict())
    d["pylon"].update(upd.rig_values(params))
    fitted = rig_from_dict(d, "fitted beam")
    v_rigid, v_flex = vc(build_model(fitted, flexible=False)), vc(build_model(fitted, flexible=True))
    assert list(terms) == [BLADE_MODEL_FORM]
    assert terms[BLADE_MODEL_FORM] == pytest.approx(abs(v_flex - v_rigid), abs=2e-4)   # rig_values: 6 digits
    assert 0.02 < terms[BLADE_MODEL_FORM] < 0.2          # the demonstrator's blades: 0.05-0.10 m/s on the campaign set
    # a rig whose model has rigid blades has no flexible-blade model to compare with: no term
    rigid = _beam([f"model.shape_functions.{k}=0" for k in ("in_plane_h", "traction_w", "out_of_plane_v", "torsion_t")])
    assert BeamUpdate.from_rig(rigid).model_form(params, vc) == {}


def test_interval_calibration_reads_the_std_each_interval_stands_for():
    """Errors of exactly one std give an rms of 1; intervals twice as wide give 0.5 (the benchmarks' figure)."""
    from whirlrig.predictions.updating import interval_calibration, interval_sigma, normal_interval

    sig = [0.02, 0.05, 0.1]
    ivs = [normal_interval(12.0, s) for s in sig]
    assert [interval_sigma(iv) for iv in ivs] == pytest.approx(sig)
    one = interval_calibration([s * (-1) ** k for k, s in enumerate(sig)], ivs)
    assert one["error_over_std_rms"] == pytest.approx(1.0)
    assert one["mean_half_width_m_s"] == pytest.approx(1.6448536 * sum(sig) / 3)
    wide = interval_calibration(sig, [normal_interval(12.0, 2 * s) for s in sig])
    assert wide["error_over_std_rms"] == pytest.approx(0.5)
    assert interval_calibration([], []) == {"mean_half_width_m_s": None, "error_over_std_rms": None}
