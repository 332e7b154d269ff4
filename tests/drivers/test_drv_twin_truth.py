"""The twin's truth apart from the prediction (sim.truth): beam variants, tip-body translations, taps."""

import numpy as np
import pytest

from whirlrig.base.config import load_rig
from whirlrig.base.device_schema import SIM_SCHEMA, settings
from whirlrig.drivers.sim.twin import true_rig
from whirlrig.drivers.sim.whirl import WhirlDynamics
from whirlrig.predictions.inputs import pylon_inputs
from whirlrig.predictions.model import build_model


def test_beam_truth_variant_is_applied():
    rig = load_rig("flexible_pylon", ["sim.truth.pylon_model=beam", "sim.truth.clamp_stiffness_scale=0.8",
                                      "sim.truth.tip_inertia_scale=1.2", "sim.damping_scale=0.5",
                                      "sim.truth.unsteady_lift=theodorsen"])
    assert rig.pylon.model == "torsion_spring"                # the prediction's model is untouched
    truth = true_rig(rig, settings(SIM_SCHEMA, rig.sim))
    nominal, got = pylon_inputs(load_rig("flexible_pylon", ["pylon.model=beam"])), pylon_inputs(truth)
    assert got.model == "beam" and truth.aero.unsteady_lift == "theodorsen"
    assert got.tube.clamp_compliance_rad_N_m == pytest.approx(nominal.tube.clamp_compliance_rad_N_m / 0.8)
    for a, b in zip(nominal.bodies, got.bodies):
        assert b.transverse_inertia_kg_m2 == pytest.approx(1.2 * a.transverse_inertia_kg_m2)
        assert b.mass_kg == a.mass_kg and b.spin_inertia_kg_m2 == a.spin_inertia_kg_m2
    assert got.damping_ratios[0] == pytest.approx(0.5 * 0.01553, rel=1e-3)    # thesis C_theta as a ratio, halved
    assert "tip inertia x1.2" in truth["_source"]


def test_tip_body_translation_reaches_the_accelerometers():
    """The beam's tip translates: the twin's outputs carry u_z0'' (zero for the pivoting torsion spring), and a
    rigid-body fit over two sensor positions of the tip body recovers theta''."""
    for model, moves in (("torsion_spring", False), ("beam", True)):
        m = build_model(load_rig("flexible_pylon", [f"pylon.model={model}"]), flexible=False)
        w = WhirlDynamics(m, 0.002, amplitude_limit_rad=None)
        w.set_operating_point(9.0, 2000.0)
        w.impulse(0.004, 0.0, 0.01)
        out = np.concatenate([w.run_block_outputs(np.zeros((50, 2))) for _ in range(10)])
        assert (np.abs(out[:, 2]).max() > 0.01) == moves
        r = np.array([0.14, 0.22])
        a = out[:, 2:3] + out[:, 0:1] * r                     # a_z = u_z0'' + r theta'' at each sensor
        alpha = (a[:, 1] - a[:, 0]) / (r[1] - r[0])
        assert np.allclose(alpha, out[:, 0], atol=1e-9)
