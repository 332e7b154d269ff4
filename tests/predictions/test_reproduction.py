"""Reproduction of the thesis's demonstrator predictions (Chapter 4) with the flexible-blade model,
the default of ``whirl predict``. Thesis values: tests/data/thesis_values.yaml (vendored, with provenance)."""

import json
from pathlib import Path

import numpy as np
import yaml
import pytest

from whirlrig.predictions.deformation import whirl_mode_deformation
from whirlrig.predictions.model import build_model, rpm_to_rad_s
from whirlrig.predictions.predict import predict
from whirlrig.rig.cli import main
from whirlrig.base.config import load_rig

OMEGA = rpm_to_rad_s(2000)
REPO = Path(__file__).resolve().parents[2]
_FLEX = yaml.safe_load((REPO / "tests" / "data" / "thesis_values.yaml").read_text(encoding="utf-8"))["flexible_pylon"]
THESIS = {"v_crit": _FLEX["v_crit_m_s"], "backward_hz": tuple(_FLEX["backward_frequency_range_hz"]),
          "forward_hz": tuple(_FLEX["forward_frequency_range_hz"])}


@pytest.fixture(scope="module")
def prediction():
    """``whirl predict rig/configs/flexible_pylon.yaml --json``, run once."""
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(["predict", str(REPO / "rig" / "configs" / "flexible_pylon.yaml"), "--json"])
    assert rc == 0
    out = json.loads(buf.getvalue())
    return out, {m["name"]: m for m in out["modes"]}


def test_flexible_model_is_the_default_and_backward_mode_flutters_near_11_4(prediction):
    out, modes = prediction
    assert out["model"] == "flexible-blade"
    assert out["critical_mode"] == "backward"
    assert 10.4 <= out["v_crit_m_s"] <= 12.4                  # thesis 11.4 m/s (ours 11.93)
    b = modes["backward"]
    v, sig = np.array(b["v_m_s"]), np.array(b["real_part_1_s"])
    assert np.all(sig[v < out["v_crit_m_s"] - 0.05] < 0) and np.all(sig[v > out["v_crit_m_s"] + 0.05] > 0)
    assert v[0] == pytest.approx(7.0) and v[-1] == pytest.approx(13.0) and len(v) == 61


def test_forward_mode_stays_stable_and_is_stabilised_by_the_flow(prediction):
    _, modes = prediction
    sig = np.array(modes["forward"]["real_part_1_s"])
    assert np.all(sig < 0)
    assert sig[-1] < sig[0]                                    # Figure 4.14a: more stable as V grows


def test_whirl_frequencies_against_the_thesis(prediction):
    _, modes = prediction
    fb, ff = np.array(modes["backward"]["frequency_hz"]), np.array(modes["forward"]["frequency_hz"])
    # forward mode within 15 % over the whole range (ours 3.94 -> 3.86 Hz against 3.51 -> 3.74 Hz)
    assert abs(ff[0] / THESIS["forward_hz"][0] - 1) < 0.15
    assert abs(ff[-1] / THESIS["forward_hz"][1] - 1) < 0.15
    # backward mode within 15 % at 13 m/s (2.16 against 2.10 Hz)
    assert abs(fb[-1] / THESIS["backward_hz"][1] - 1) < 0.15
    # structure: forward above backward, their difference is the gyroscopic split J1 Omega / I
    m = build_model(load_rig("flexible_pylon"), flexible=False).core
    split = m.J1_kg_m2 * OMEGA / m.pitch_inertia_kg_m2() / (2 * np.pi)
    np.testing.assert_allclose(ff - fb, split, rtol=0.05)


@pytest.mark.xfail(strict=True, reason="known gap: at 7 m/s our backward whirl is at 2.21 Hz against the thesis's "
                   "1.74 Hz (+27 %); the thesis's frequencies imply an extra destabilising stiffness of about "
                   "2 N.m/rad at 7 m/s that decays with V, which no term of the printed model with consistent "
                   "signs produces (see the report of issue 3)")
def test_backward_frequency_at_7_m_s_within_15_percent(prediction):
    _, modes = prediction
    assert abs(modes["backward"]["frequency_hz"][0] / THESIS["backward_hz"][0] - 1) < 0.15


def test_whirl_shape_phase_and_amplitude_ratio(prediction):
    _, modes = prediction
    np.testing.assert_allclose(modes["backward"]["phase_deg"], 90.0, atol=1.0)
    np.testing.assert_allclose(modes["forward"]["phase_deg"], -90.0, atol=1.0)
    for name in ("backward", "forward"):
        np.testing.assert_allclose(modes[name]["amplitude_ratio"], 0.5, atol=0.01)
        assert modes[name]["tracking"]["min_row_index"] > 10
        assert modes[name]["tracking"]["min_column_index"] > 10


def test_aerodynamic_work_signs(prediction):
    out, modes = prediction
    wf = np.array(modes["forward"]["aero_work_J"])
    assert np.all(wf < 0)                                       # Figure 4.15: stabilising over the range
    assert wf[-1] < wf[0]                                       # ... and more so as V grows
    b = modes["backward"]
    v, wb = np.array(b["v_m_s"]), np.array(b["aero_work_J"])
    assert np.all(wb[v >= out["v_crit_m_s"]] > 0)               # Figure 4.19: the flow feeds the mode
    assert np.all(np.diff(wb) > 0)                              # increasingly with V


@pytest.mark.parametrize("length, unstable", [(0.06, False), (0.10, False), (0.105, False), (0.11, True), (0.135, True)])
def test_pylon_length_threshold(length, unstable):
    """Figure 4.12-4.13: pylon lengths below 0.11 m are stable over 7-13 m/s."""
    rig = load_rig("flexible_pylon", [f"pylon.length_m={length}"])
    pred = predict(build_model(rig), np.arange(7.0, 13.0 + 1e-9, 0.5), OMEGA)
    b = pred.mode("backward")
    assert (pred.v_crit_m_s is not None) == unstable
    assert (np.max(b.real_part_1_s) > 0) == unstable
    assert np.all(pred.mode("forward").real_part_1_s < 0)


def test_rigid_pylon_with_springs_trends():
    """Figure 4.27: the backward real part grows as the spring stiffness decreases and as V increases."""
    sig = {}
    for k in (300.0, 500.0, 800.0):
        rig = load_rig("rigid_pylon_springs", [f"pylon.spring_pitch_N_m={k}", f"pylon.spring_yaw_N_m={k}"])
        pred = predict(build_model(rig), np.array([10.0, 11.0, 12.0, 13.0]), OMEGA)
        assert pred.model == "flexible-blade"
        sig[k] = pred.mode("backward").real_part_1_s
        assert np.all(np.diff(sig[k]) > 0)
        assert np.all(pred.mode("forward").real_part_1_s < 0)
    assert np.all(sig[300.0] > sig[500.0]) and np.all(sig[500.0] > sig[800.0])


def test_shape_function_convergence():
    """V_crit changes by less than 1 % from (6, 4, 6, 5) to (8, 6, 8, 7) shape functions."""
    grid = np.arange(10.5, 13.0 + 1e-9, 0.25)
    vc = []
    for counts in ((6, 4, 6, 5), (8, 6, 8, 7)):
        rig = load_rig("flexible_pylon", [f"model.shape_functions.{k}={n}" for k, n in
                                          zip(("in_plane_h", "traction_w", "out_of_plane_v", "torsion_t"), counts)])
        vc.append(predict(build_model(rig), grid, OMEGA).v_crit_m_s)
    assert abs(vc[1] / vc[0] - 1) < 0.01
    assert abs(vc[1] / vc[0] - 1) < 1e-4                        # in fact far better (3e-7)


def test_rigid_blades_option_and_blade_flexibility_effect():
    rig = load_rig("flexible_pylon")
    grid = np.arange(10.5, 13.0 + 1e-9, 0.25)
    flex = predict(build_model(rig), grid, OMEGA).v_crit_m_s
    rigid = predict(build_model(rig, flexible=False), grid, OMEGA).v_crit_m_s
    # the APC blades are stiff (first flap 224 Hz against 33 Hz rotor speed): flexibility shifts V_crit a little,
    # and upwards (stabilising, as de Gaudemaris states)
    assert 0 < flex - rigid < 0.2


def test_blade_deformation_of_the_backward_mode():
    """Figure 4.23: out-of-plane deformation much larger than in-plane, growing towards the tip."""
    m = build_model(load_rig("flexible_pylon"))
    d = whirl_mode_deformation(m, 13.0, OMEGA, "backward", t_s=10.0, normalise="pylon")
    assert d.v_m.shape == (3, 41) and d.x2_m.shape == (3, 41)
    assert np.abs(d.v_m).max() > 50 * np.abs(d.h_m).max()
    tip = np.argmax(np.abs(d.v_m[:, -1]))
    assert np.all(np.diff(np.abs(d.v_m[tip])) >= -1e-12)       # grows from root to tip
    np.testing.assert_allclose(d.x2_m, -d.v_m)                 # eq. 3.156
    r = d.r_m
    np.testing.assert_allclose(np.hypot(d.y2_m, d.z2_m)[:, 0], r[0], rtol=1e-6)   # the root does not move
    # eq. 3.156 against a direct rotation of (h, r + w, v) by P_n (eq. 3.30)
    from whirlrig.predictions.rigid import blade_rotation

    for n in range(3):
        P = blade_rotation(d.alpha_rad[n])
        xyz = P @ np.stack([d.h_m[n], r + d.w_m[n], d.v_m[n]])
        np.testing.assert_allclose(xyz, np.stack([d.x2_m[n], d.y2_m[n], d.z2_m[n]]), atol=1e-15)
