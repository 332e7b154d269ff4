"""The de Gaudemaris verification case (thesis Section 3.1.12, Table 3.1, Appendix B) with ``whirl map``:
stability boundaries in the pylon stiffness K_theta = K_psi against the blade stiffnesses, the
torsion-only statement of Figure B.9, and symmetry/limit checks that hold in closed form."""

import json

import numpy as np
import pytest

from whirlrig.predictions.eigen import eigen
from whirlrig.predictions.model import build_model
from whirlrig.rig.cli import main
from whirlrig.rig.commands.map import compute_map
from whirlrig.base.config import config_path, load_rig, load_yaml

CASE = "gaudemaris_test_case"
OMEGA = 157.0
RPM = 1499.239565
V = 150.0
K_BOTH = ["pylon.stiffness_pitch_Nm_rad", "pylon.stiffness_yaw_Nm_rad"]


def only(h=0, w=0, v=0, t=0):
    return [f"model.shape_functions.in_plane_h={h}", f"model.shape_functions.traction_w={w}",
            f"model.shape_functions.out_of_plane_v={v}", f"model.shape_functions.torsion_t={t}"]


@pytest.fixture(scope="module")
def raw():
    return load_yaml(config_path(CASE))


def kbar(K):
    """K_bar = K / (J_tot Omega^2) (Section 3.1.12, read as printed J_tot^2 / Omega^2 -> J_tot Omega^2)."""
    rig = load_rig(CASE)
    m = build_model(rig, flexible=False).core
    return K / (m.pitch_inertia_kg_m2() * OMEGA**2)


def test_torsion_only_without_aerodynamics_is_stable_everywhere(raw):
    """Figure B.9: torsion only, prestress, no aerodynamics: "stable for all stiffness configurations"
    except "a small region near the origin, negligible". The residual region is real physics: the blade's
    torsional damping acts in the rotating frame, and rotating damping feeds a forward whirl slower than
    the spin (Kimball's rule). So: sigma > 0 exactly where the forward whirl is slower than Omega (soft
    pylon, K_bar < 1), stable once it is faster, tiny everywhere, and neutral without C_tor."""
    ks = np.geomspace(1e1, 1e7, 13)
    gis = [1.0, 30.0, 800.0, 1e4]
    out = compute_map(raw, CASE, only(t=3), ["propeller.blade.GI_torsion_N_m2"], gis, K_BOTH, ks, V, RPM,
                      aero=False, jobs=1)
    sig = np.array(out["sigma_any_mode_1_s"])          # [iy][ix]
    wf = 2 * np.pi * np.array(out["f_forward_hz"])
    assert np.all(sig < 1e-3)                           # nowhere a significant instability
    assert np.all(sig[:, 2] < 2e-8)                     # Table 3.1 blade (GI = 800): sigma < 2e-8 1/s, negligible
    clear = np.abs(sig) > 1e-10
    assert clear.sum() > 40
    np.testing.assert_array_equal((sig > 0)[clear], (wf < OMEGA)[clear])   # Kimball's rule
    assert np.all(sig[kbar(ks) > 1.5, :] < 0)          # away from the origin: damped
    undamped = compute_map(raw, CASE, only(t=3) + ["propeller.blade_damping.torsion_N_s=0"],
                           ["propeller.blade.GI_torsion_N_m2"], [1.0], K_BOTH, ks, V, RPM, aero=False, jobs=1)
    assert np.max(np.abs(undamped["sigma_any_mode_1_s"])) < 1e-8


def test_out_of_plane_flexibility_stabilises_and_tends_to_the_rigid_boundary(raw):
    """Figures 3.9, B.1 (out-of-plane only, aerodynamics, no prestress): the critical K_theta = K_psi
    of the flexible blade is far below that of rigid blades for the Table 3.1 blade, and approaches the
    rigid-blade boundary as EI_x grows."""
    ks = np.geomspace(1e4, 4e5, 25)
    rigid = compute_map(raw, CASE, [], ["propeller.blade.EI_out_of_plane_N_m2"], [8000.0], K_BOTH, ks, V, RPM,
                        rigid=True, jobs=1)
    (k_rigid,) = rigid["boundary"][0]["y_whirl"]
    assert 0.4 < kbar(k_rigid) < 1.0                    # K_bar_crit of rigid blades (about 0.64)
    flex = compute_map(raw, CASE, only(v=4) + ["model.prestress=false"], ["propeller.blade.EI_out_of_plane_N_m2"],
                       [8000.0, 1e5, 1e8], K_BOTH, ks, V, RPM, jobs=1)
    kc = [b["y_whirl"][0] for b in flex["boundary"]]
    assert kc[0] < 0.3 * k_rigid                         # "blade flexibility significantly stabilises"
    assert kc[0] < kc[1] < kc[2]
    assert kc[2] == pytest.approx(k_rigid, rel=2e-3)    # stiff-blade limit = rigid blades
    # below the boundary the tracked whirl mode is unstable, above it stable
    sw = np.array(flex["sigma_whirl_1_s"])
    assert sw[0, 0] > 0 > sw[-1, 0]


def test_in_plane_blade_without_prestress_diverges_or_ground_resonates(raw):
    """Figures B.4-B.6 (in-plane only, no aerodynamics, no prestress): the lag stiffness is EI_z minus
    spin softening, so (1) the blade diverges at any pylon stiffness iff its non-rotating lag frequency
    1.8751^2 sqrt(EI_z / (m L^4)) is below Omega; (2) just above, the rotating lag frequency omega_z is
    small and the regressing lag mode (Omega - omega_z in the fixed frame) meets the forward pylon whirl:
    ground resonance (Coleman), a band of K around omega_f(K) = Omega - omega_z, stable outside it;
    (3) with prestress the same blade is stable everywhere."""
    import scipy.linalg as sla

    ei_star = OMEGA**2 * 1.0715 * 1.2**4 / 1.8751**4
    ks = np.geomspace(3e4, 1e6, 24)
    out = compute_map(raw, CASE, only(h=4) + ["model.prestress=false"], ["propeller.blade.EI_in_plane_N_m2"],
                      [0.97 * ei_star, 1.03 * ei_star], K_BOTH, ks, V, RPM, aero=False, jobs=1)
    sig = np.array(out["sigma_any_mode_1_s"])
    assert np.all(sig[:, 0] > 1.0)                      # (1) divergence of the collective lag mode
    (k_lo, k_hi) = out["boundary"][1]["y_any_mode"]      # (2) one unstable band
    assert np.max(sig[:, 1]) > 5.0
    assert np.all(sig[(ks < 0.9 * k_lo) | (ks > 1.1 * k_hi), 1] < 1e-7)
    rig = load_rig(CASE, only(h=4) + ["model.prestress=false", f"propeller.blade.EI_in_plane_N_m2={1.03 * ei_star}"])
    bs = build_model(rig).core.blade
    w_lag = np.sqrt(sla.eigh(bs.K + OMEGA**2 * bs.N_per_omega2, bs.M, eigvals_only=True)[0])
    assert w_lag < 0.25 * OMEGA
    rigid = compute_map(raw, CASE, [], ["propeller.blade.EI_in_plane_N_m2"], [ei_star], K_BOTH, ks, V, RPM,
                        rigid=True, aero=False, jobs=1)
    wf = 2 * np.pi * np.array(rigid["f_forward_hz"])[:, 0]
    k_star = np.interp(OMEGA - w_lag, wf, ks)            # forward whirl of the pylon at Omega - omega_z
    assert k_lo < k_star < k_hi
    pre = compute_map(raw, CASE, only(h=4), ["propeller.blade.EI_in_plane_N_m2"], [0.97 * ei_star], K_BOTH, ks,
                      V, RPM, aero=False, jobs=1)
    assert np.all(np.array(pre["sigma_any_mode_1_s"]) < 1e-7)   # (3)


def test_map_is_symmetric_in_pitch_and_yaw_stiffness():
    """Figures B.7, B.10 (K_theta against K_psi): the rotor is axisymmetric after MBC, so swapping
    K_theta and K_psi is a quarter turn of the axes and leaves every eigenvalue unchanged
    (full flexible blades, aerodynamics and prestress)."""
    a, b = 1.2e5, 3.1e5
    lam = []
    for kt, kp in ((a, b), (b, a)):
        rig = load_rig(CASE, [f"pylon.stiffness_pitch_Nm_rad={kt}", f"pylon.stiffness_yaw_Nm_rad={kp}"])
        ss = build_model(rig).state_space(V, OMEGA)
        lam.append(np.sort_complex(eigen(ss.A).eigenvalues))
    np.testing.assert_allclose(lam[0], lam[1], rtol=0, atol=1e-8 * np.abs(lam[0]).max())


def test_whirl_map_command_json_and_plot(tmp_path, capsys):
    rc = main(["map", CASE, "--x", "propeller.blade.EI_out_of_plane_N_m2=4000:16000:2",
               "--y", "pylon.stiffness_pitch_Nm_rad,pylon.stiffness_yaw_Nm_rad=1e4:2e5:4", "--log-y",
               "--set", "model.shape_functions.in_plane_h=2", "--jobs", "2", "--json", "--plot", str(tmp_path)])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out["model"] == "flexible-blade" and out["v_m_s"] == 150.0
    assert np.array(out["sigma_whirl_1_s"]).shape == (4, 2)
    assert out["y"][0] == pytest.approx(1e4) and out["y"][-1] == pytest.approx(2e5)
    assert all(len(b["y_whirl"]) == 1 for b in out["boundary"])     # one crossing per column in this range
    assert out["tracking"]["min_row_index"] > 1 and out["tracking"]["min_column_index"] > 1
    assert (tmp_path / "stability_map.png").stat().st_size > 10_000


def test_whirl_map_reports_bad_keys_clearly(capsys):
    rc = main(["map", CASE, "--x", "pylon.stiffnes_pitch_Nm_rad=1:2:2", "--y", "pylon.length_m=0.1:0.2:2"])
    assert rc == 2
    err = capsys.readouterr().err
    assert "stiffnes_pitch_Nm_rad" in err and "did you mean" in err
    rc = main(["map", CASE, "--x", "pylon.length_m=0.1:0.2:1", "--y", "pylon.length_m=0.1:0.2:2"])
    assert rc == 2


def test_rigid_blade_map_in_pitch_and_yaw_stiffness_is_symmetric(raw):
    """Figure B.7 layout (K_theta against K_psi) with rigid blades: the any-mode instability set is
    symmetric about the diagonal, the whirl-flutter region straddles it (isotropic support is the most
    critical, Reed) and the labelling of the tracked whirl modes is symmetric away from the divergence edge."""
    ks = np.linspace(1e3, 3e5, 8)
    out = compute_map(raw, CASE, [], ["pylon.stiffness_pitch_Nm_rad"], ks, ["pylon.stiffness_yaw_Nm_rad"], ks, V, RPM,
                      rigid=True, jobs=1)
    ua, uw = np.array(out["unstable_any_mode"]), np.array(out["unstable_whirl"])
    np.testing.assert_array_equal(ua, ua.T)
    np.testing.assert_array_equal(uw[1:, 1:], uw[1:, 1:].T)
    diag = np.diag(uw)
    assert diag[1] and not diag[-1]                   # unstable at low isotropic stiffness, stable above ~1.9e5
    assert uw[2, 2] and not uw[2, 6]                  # leaving the diagonal stabilises
