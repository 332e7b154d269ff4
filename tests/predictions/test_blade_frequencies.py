"""Blade alone: Rayleigh-Ritz frequencies against closed forms (Euler-Bernoulli cantilever,
uniform bar in traction and torsion), the exact rotating cantilever (Wright et al. 1982 /
Hodges & Rutkowski 1981), and Southwell's trend used by the thesis (Section 3.1.12)."""

import numpy as np
import pytest
import scipy.linalg as sla

from whirlrig.predictions.blade_structure import blade_structure
from whirlrig.predictions.sections import BladeSections
from whirlrig.predictions.shape_functions import ShapeFunctions, gauss_legendre

# de Gaudemaris blade, Table 3.1
M_L, J_L, EA, EIX, EIZ, GI = 1.0715, 8.407e-4, 1.5e8, 8000.0, 12000.0, 800.0


def uniform(r0=0.0, R=1.2, n=48, **kw):
    p = dict(m=M_L, j=J_L, EA=EA, EIx=EIX, EIz=EIZ, GI=GI)
    p.update(kw)
    r, _ = gauss_legendre(r0, R, n)
    o = np.ones_like(r)
    return BladeSections(r, 0.15 * o, 0 * o, np.nan * o, p["m"] * o, p["j"] * o, p["EA"] * o, p["EIx"] * o,
                         p["EIz"] * o, p["GI"] * o, r0, R)


def field_frequencies(bs, field, omega=0.0, prestress=True, softening=True):
    s = bs.shapes.slices()[field]
    K = bs.K[s, s] + omega**2 * ((bs.Kp_per_omega2[s, s] if prestress else 0) + (bs.N_per_omega2[s, s] if softening else 0))
    return np.sqrt(sla.eigh(K, bs.M[s, s], eigvals_only=True))


@pytest.mark.parametrize("r0", [0.0, 0.3])
@pytest.mark.parametrize("counts", [(4, 2, 4, 3), (6, 4, 6, 5)])
def test_non_rotating_cantilever_flap_and_lag_match_euler_bernoulli(r0, counts):
    R = 1.2
    L = R - r0
    bs = blade_structure(uniform(r0, R), ShapeFunctions(*counts, r0, R))
    for field, EI in (("v", EIX), ("h", EIZ)):       # out-of-plane (flap) with EI_x, in-plane (lag) with EI_z
        w = field_frequencies(bs, field)
        w1 = 1.8751**2 * np.sqrt(EI / (M_L * L**4))
        assert w[0] == pytest.approx(w1, rel=5e-3)    # issue target 0.5 %; actual ~4e-6 (1.8751 is rounded)
        assert w[0] == pytest.approx(w1, rel=2e-5)
        w2 = 4.69409**2 * np.sqrt(EI / (M_L * L**4))
        assert w[1] == pytest.approx(w2, rel=6e-3 if counts[0] == 4 else 2e-5)


def test_traction_and_torsion_match_the_uniform_bar():
    R = 1.2
    bs = blade_structure(uniform(0.0, R), ShapeFunctions(6, 6, 6, 6, 0.0, R))
    assert field_frequencies(bs, "w")[0] == pytest.approx(np.pi / 2 * np.sqrt(EA / (M_L * R**2)), rel=1e-7)
    assert field_frequencies(bs, "t")[0] == pytest.approx(np.pi / 2 * np.sqrt(GI / (J_L * R**2)), rel=1e-7)


# first flap frequency of a rotating uniform cantilever, omega sqrt(m L^4 / EI), against the rotation
# speed Lambda = Omega sqrt(m L^4 / EI) (Wright, Smith, Thresher & Wang 1982; Hodges & Rutkowski 1981)
ROTATING_FLAP = [(0, 3.5160), (1, 3.6817), (2, 4.1373), (3, 4.7973), (4, 5.5850), (5, 6.4495), (6, 7.3604),
                 (8, 9.2568), (10, 11.2023), (12, 13.1702)]


def test_rotating_flap_frequency_matches_the_exact_rotating_beam():
    R = 1.2
    bs = blade_structure(uniform(0.0, R, j=0.0), ShapeFunctions(0, 0, 8, 0, 0.0, R))
    ref = np.sqrt(EIX / (M_L * R**4))
    for lam, expected in ROTATING_FLAP:
        w = field_frequencies(bs, "v", omega=lam * ref)[0]
        assert w / ref == pytest.approx(expected, rel=5e-5)
    # and prestress is what raises it: without K_p the flap frequency does not move with Omega
    w = field_frequencies(bs, "v", omega=6 * ref, prestress=False)[0]
    assert w / ref == pytest.approx(3.5160, rel=5e-5)


def test_southwell_trend_of_the_thesis_validation():
    """gamma_beta1 = sqrt(1 + EI_bar) (Section 3.1.12) is the hinged-blade law (Southwell coefficient 1).
    A clamped uniform blade has omega^2 = omega_0^2 + K_s Omega^2 with K_s between 1 (soft blade) and
    1.193 (stiff blade), so the thesis's ratio is followed within 2 % for stiff blades (EI_bar >= 4, gamma_beta1 >= 2.24)
    and within 6.5 % everywhere."""
    R = 1.2
    bs = blade_structure(uniform(0.0, R, j=0.0), ShapeFunctions(0, 0, 8, 0, 0.0, R))
    w0 = field_frequencies(bs, "v")[0]
    worst = 0.0
    for ei_bar in np.geomspace(0.05, 200, 40):
        omega = w0 / np.sqrt(ei_bar)                  # EI_bar = 1.8751^4 EI / (L^4 m Omega^2) = (w0 / Omega)^2
        ratio = field_frequencies(bs, "v", omega=omega)[0] / omega
        thesis = np.sqrt(1 + ei_bar)
        dev = ratio / thesis - 1
        assert dev > 0                                # a clamped blade is stiffer than the hinged law
        worst = max(worst, dev)
        if ei_bar >= 4.0:
            assert dev < 0.02
        # Southwell coefficient bounds
        ks = (ratio**2 * omega**2 - w0**2) / omega**2
        assert 1.0 - 1e-6 < ks < 1.1935
    assert 0.055 < worst < 0.065
    # stiff limit: the Southwell coefficient of the first cantilever mode, 1.193
    omega = w0 / 30.0
    ks = (field_frequencies(bs, "v", omega=omega)[0] ** 2 - w0**2) / omega**2
    assert ks == pytest.approx(1.1933, abs=2e-3)


def test_in_plane_spin_softening_and_lag_frequency():
    # in-plane: prestress minus softening, omega^2 = omega_0^2 + (K_s - 1) Omega^2 (K_s of the lag mode)
    R = 1.2
    bs = blade_structure(uniform(0.0, R), ShapeFunctions(6, 0, 0, 0, 0.0, R))
    w0 = field_frequencies(bs, "h")[0]
    om = 157.0
    w = field_frequencies(bs, "h", omega=om)[0]
    ks = (w**2 - w0**2) / om**2 + 1
    assert 1.0 < ks < 1.1935
    # without prestress the lag frequency drops as sqrt(omega_0^2 - Omega^2)
    w_np = field_frequencies(bs, "h", omega=om, prestress=False)[0]
    assert w_np == pytest.approx(np.sqrt(w0**2 - om**2), rel=1e-9)


def test_gaudemaris_blade_flap_frequency_ratio():
    # Table 3.1 blade at 157 rad/s: EI_bar = 1.806, gamma_beta1 = 1.675; the clamped blade is 3.2 % stiffer
    R, om = 1.2, 157.0
    bs = blade_structure(uniform(0.0, R), ShapeFunctions(4, 2, 4, 3, 0.0, R))
    ei_bar = 1.8751**4 * EIX / (R**4 * M_L * om**2)
    assert ei_bar == pytest.approx(1.806, abs=1e-3)
    ratio = field_frequencies(bs, "v", omega=om)[0] / om
    assert ratio == pytest.approx(1.7289, rel=1e-3)
    assert ratio / np.sqrt(1 + ei_bar) - 1 == pytest.approx(0.032, abs=2e-3)
