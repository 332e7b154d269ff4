"""The ground test's model update inside the campaign (issue 11): the beam model fitted to the ground
test's modes recovers the truth it was measured on, re-predicts V_crit with an interval that covers the
true one, says why; a ground test without rotor-speed steps is refused with the reason."""

from __future__ import annotations

import numpy as np
import pytest

from whirlrig.base.config import load_rig
from whirlrig.predictions.model import rpm_to_rad_s
from whirlrig.predictions.predict import predict
from whirlrig.predictions.updating import BeamUpdate
from whirlrig.procedures.campaign_model import CampaignModel
from whirlrig.procedures.commands import Assessment, ModeEstimate, UpdateModel
from whirlrig.procedures.plan import load_plan

RPMS = (0.0, 1000.0, 1500.0, 2000.0)


@pytest.fixture(scope="module")
def setup():
    rig = load_rig("flexible_pylon")
    cm = CampaignModel(rig, load_plan("demonstrator", rig=rig))
    upd = BeamUpdate.from_rig(cm.beam_rig())
    x0 = upd.nominal()
    truth = dict(x0, clamp_stiffness_Nm_rad=0.8 * x0["clamp_stiffness_Nm_rad"], tip_inertia_scale=1.1)
    return cm, upd, truth


def _ground(upd, params, rpms=RPMS):
    """Assessments as the ground test would give them: the truth's modes with small stds."""
    out = []
    for k, rpm in enumerate(rpms):
        modes = upd(params, rpm)[: 1 if rpm == 0 else 2]
        est = tuple(ModeEstimate(m.name, m.frequency_hz, m.damping_ratio, 1e-3 * m.frequency_hz, 2e-4) for m in modes)
        out.append(Assessment(k + 1, k, 0.0, rpm, 0, 1, est, phase="ground"))
    return tuple(out)


def test_the_update_recovers_the_truth_and_its_interval_covers_the_true_v_crit(setup):
    cm, upd, truth = setup
    u = cm.update(UpdateModel(_ground(upd, truth), (8.0, 14.0), 2000.0, request_id=3), None)
    assert u.error == "" and u.request == 3 and u.updated.updated
    # clamp stiffness and tip inertia trade off against each other in the pylon frequencies (a valley of the fit:
    # 135-154 N.m/rad for a true 160 on noise-free data, depending on round-off); what the campaign uses is
    # the updated model's whirl modes and V_crit, and those the ground test fixes
    pt = predict(upd.model(truth), np.arange(8.0, 14.01, 0.25), rpm_to_rad_s(2000.0), rpm=2000.0)
    for n in ("backward", "forward"):
        pm = u.updated.mode(n)
        f = np.interp(pt.mode(n).v_m_s, pm.v_m_s, pm.frequency_hz)
        assert np.max(np.abs(f / pt.mode(n).frequency_hz - 1)) < 0.005, n
    v_true = pt.v_crit_m_s
    lo, hi = u.updated.v_crit_interval_m_s
    assert lo <= v_true <= hi and abs(u.updated.v_crit_m_s - v_true) < 0.05
    assert "fitted clamp stiffness" in u.reason and "nominal beam model" in u.reason
    # the interval holds the rigid-blade update's model-form term (the rig's model has flexible blades), named
    assert "blade flexibility" in u.reason and hi - lo > 2 * 1.64 * 0.02
    # the updated whirl modes carry their own std (the fit's covariance, delta method): finite, positive,
    # small against the ground test's 0.1 % frequency std (the model-mismatch check compares in it)
    for n in ("backward", "forward"):
        pm = u.updated.mode(n)
        assert pm.frequency_std_hz is not None and np.all(np.isfinite(pm.frequency_std_hz))
        assert np.all(pm.frequency_std_hz > 0) and np.all(pm.frequency_std_hz < 3e-3 * pm.frequency_hz)
        assert np.all(pm.damping_std > 0) and np.all(pm.damping_std < 1e-3)
    # the updated prediction carries its taps (the tunnel steps' are sized on the updated model)
    assert len(u.updated.taps) >= len(load_plan("demonstrator").steps)


def test_a_ground_test_without_rotor_speed_steps_is_refused(setup):
    cm, upd, truth = setup
    u = cm.update(UpdateModel(_ground(upd, truth, rpms=(0.0,)), (8.0, 14.0), 2000.0, request_id=1), None)
    assert u.updated is None and "no rotor-speed step" in u.error
    u = cm.update(UpdateModel((), (8.0, 14.0), 2000.0, request_id=1), None)
    assert u.updated is None and "no ground-test step identified" in u.error


def test_the_updated_rig_yaml_is_a_rig_file_of_the_updated_model(setup):
    """``rig.updated.yaml`` (the recording's attachment, what ``whirl analyze`` predicts with) validates as a rig
    file and predicts what the campaign's updated model predicted: V_crit within 0.01 m/s (6 significant digits)."""
    import yaml

    from whirlrig.base.config import rig_from_dict
    from whirlrig.predictions.model import build_model

    cm, upd, truth = setup
    u = cm.update(UpdateModel(_ground(upd, truth), (8.0, 14.0), 2000.0, request_id=3), None)
    assert u.rig_yaml.startswith("# ") and "updated from the campaign's ground test" in u.rig_yaml
    rig = rig_from_dict(yaml.safe_load(u.rig_yaml), "rig.updated.yaml")
    assert rig.pylon.model == "beam" and rig.pylon.clamp_compliance_rad_N_m > 0
    p = predict(build_model(rig, flexible=False), np.arange(8.0, 14.01, 0.25), rpm_to_rad_s(2000.0), rpm=2000.0)
    assert abs(p.v_crit_m_s - u.updated.v_crit_m_s) < 0.01
