"""The finite-element tube with tip bodies (predictions/structure.py) against closed forms.

Reference figures: the thesis's tube (Table 4.6: PVC, E = 2.8 GPa, rho = 1450 kg/m3, D/d = 10/8 mm,
L = 0.135 m), the tip mass of eq. 4.9 (0.92 kg: motor 0.8 kg, Table 4.1, and propeller 0.12 kg,
Table 4.4) and its result 5.22 Hz (eq. 4.10).
"""

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import brentq

from whirlrig.base.config import load_rig
from whirlrig.predictions.model import build_model, rpm_to_rad_s
from whirlrig.predictions.pylon import cantilever_tip_mass_frequency_hz
from whirlrig.predictions.structure import TipBody, Tube, beam_structure, hub_static_compliance

E, RHO, D, DI, L = 2.8e9, 1450.0, 0.010, 0.008, 0.135
TIP_MASS = 0.92          # eq. 4.9
F_EQ_4_10 = 5.22         # Hz


def tube(**kw):
    args = dict(length_m=L, outer_diameter_m=D, inner_diameter_m=DI, young_Pa=E, density_kg_m3=RHO, elements=8)
    args.update(kw)
    return Tube(**args)


def frequencies_hz(st, extra_mass=None):
    M = st.M if extra_mass is None else st.M + extra_mass
    w2 = np.linalg.eigvals(np.linalg.solve(M, st.K)).real
    return np.sort(np.sqrt(np.clip(w2, 0, None))) / (2 * math.pi)


def exact_tip_mass_roots(mu: float, n: int = 2):
    """Roots lambda of 1 + cos l cosh l + mu l (cos l sinh l - sin l cosh l) = 0 (Euler-Bernoulli cantilever with a
    tip point mass mu = M / (rho A L)); omega = lambda^2 sqrt(EI / (rho A L^4))."""
    def f(x):
        return 1 + math.cos(x) * math.cosh(x) + mu * x * (math.cos(x) * math.sinh(x) - math.sin(x) * math.cosh(x))
    grid = np.linspace(1e-3, 12.0, 6000)
    vals = [f(x) for x in grid]
    roots = [brentq(f, grid[i], grid[i + 1]) for i in range(len(grid) - 1) if vals[i] * vals[i + 1] < 0]
    return roots[:n]


def exact_frequency_hz(mu: float, k: int = 0, t=None) -> float:
    t = t or tube()
    lam = exact_tip_mass_roots(mu, k + 1)[k]
    return lam**2 * math.sqrt(t.EI_N_m2 / (RHO * t.area_m2 * L**4)) / (2 * math.pi)


def point_mass_beam(m_tip, elements=8, rotary=False):
    return beam_structure(tube(elements=elements), (TipBody("tip", m_tip, 0.0),), 0.0, 0.0, 0.0, (0.0,),
                          rotary_inertia=rotary)


def test_tip_mass_cantilever_against_eq_4_9_and_exact():
    t = tube()
    mu = TIP_MASS / (RHO * t.area_m2 * L)
    f_fe = frequencies_hz(point_mass_beam(TIP_MASS))[0]
    f_exact = exact_frequency_hz(mu)
    f_49 = cantilever_tip_mass_frequency_hz(t.EI_N_m2, L, TIP_MASS, RHO * t.area_m2 * L)
    assert abs(f_fe / f_exact - 1) < 5e-3
    assert abs(f_fe / f_49 - 1) < 5e-3
    assert abs(f_fe / F_EQ_4_10 - 1) < 5e-3
    # and where the beam's own mass matters (eq. 4.9 is Rayleigh's estimate; the exact root decides)
    for m_tip in (0.0055, 0.05):
        mu = m_tip / (RHO * t.area_m2 * L)
        assert abs(frequencies_hz(point_mass_beam(m_tip))[0] / exact_frequency_hz(mu) - 1) < 5e-3


def test_fe_convergence_of_the_second_mode():
    """Second bending frequency (the first is nearly exact already): the error falls like h^4."""
    t = tube()
    mu = TIP_MASS / (RHO * t.area_m2 * L)
    exact = exact_frequency_hz(mu, k=1)
    errs = [abs(frequencies_hz(point_mass_beam(TIP_MASS, n))[2] / exact - 1) for n in (2, 4, 8, 16)]
    assert all(b < a for a, b in zip(errs, errs[1:]))
    assert errs[0] / errs[1] > 10 and errs[1] / errs[2] > 10     # ~16 for h^4
    assert errs[3] < 1e-5
    # the production mesh (8 elements) on the first frequency of the estimated tip bodies
    rig = load_rig("flexible_pylon", ["pylon.model=beam"])
    f8 = frequencies_hz(build_model(rig, flexible=False).core.support, None)
    rig32 = load_rig("flexible_pylon", ["pylon.model=beam", "pylon.elements=13"])
    f32 = frequencies_hz(build_model(rig32, flexible=False).core.support, None)
    assert abs(f8[0] / f32[0] - 1) < 1e-5


@pytest.mark.parametrize("compliance", [0.0, 0.05])
@pytest.mark.parametrize("hub", [0.0, 0.09])
def test_static_compliances_exact(compliance, hub):
    t = tube(clamp_compliance_rad_N_m=compliance)
    st = beam_structure(t, (TipBody("tip", 0.5, 0.03),), hub, 0.12, 4e-4, (0.01,))
    EI, c = t.EI_N_m2, compliance
    # tube end: (w, slope) per (F, M) of a cantilever on a root rotational spring
    end = np.array([[L**3 / (3 * EI) + c * L * L, L**2 / (2 * EI) + c * L],
                    [L**2 / (2 * EI) + c * L, L / EI + c]])
    # hub d ahead: u = w + d slope, a force F at the hub is F and M = F d at the tube end
    T = np.array([[1.0, hub], [0.0, 1.0]])
    exact = T @ end @ T.T
    got = hub_static_compliance(st)
    assert np.allclose(got, exact, rtol=1e-3, atol=0)
    assert np.max(np.abs(got / exact - 1)) < 1e-9          # Hermite elements are exact for tip loads


def test_conservative_beam_has_imaginary_eigenvalues():
    rig = load_rig("flexible_pylon", ["pylon.model=beam", "pylon.modal_damping_ratio_1=0.0",
                                      "pylon.clamp_compliance_rad_N_m=0.02"])
    m = build_model(rig, flexible=False, aero=False)
    lam = np.linalg.eigvals(m.state_space(0.0, rpm_to_rad_s(2000)).A)
    assert np.max(np.abs(lam.real)) < 1e-9 * np.max(np.abs(lam))
    assert m.n_dof == 34


def test_rigid_tube_on_root_spring_is_the_torsion_spring_model():
    """E -> infinity as a constraint, root spring 1/K, the tip mass at the tube end, spin J1p (the thesis's
    pylon term), the propeller at the tube end: the state matrix equals the thesis model's to round-off."""
    rig = load_rig("flexible_pylon", ["motor.length_m=0.0"])
    thesis = build_model(rig, flexible=False)
    core = thesis.core
    py = core.structure
    K = core.stiffness_Nm_rad[0]
    I_tot = float(core.mass()[0, 0])
    zeta = core.damping_N_m_s_rad[0] / (2 * math.sqrt(K * I_tot))
    st = beam_structure(tube(clamp_compliance_rad_N_m=1.0 / K), (TipBody("motor", core.motor_mass_kg, 0.0,
                        spin_inertia_kg_m2=core.pylon_polar_inertia_kg_m2),), 0.0,
                        core.propeller_mass_kg, core.J2_kg_m2, (zeta,), rigid_tube=True)
    beam = replace(core, support=st)
    for v, rpm in ((5.0, 1000.0), (9.0, 2000.0), (13.0, 2000.0)):
        a = thesis.state_space(v, rpm_to_rad_s(rpm)).A
        b = type(thesis)(beam, True).state_space(v, rpm_to_rad_s(rpm)).A
        assert np.max(np.abs(a - b)) <= 1e-12 * np.max(np.abs(a))
    assert py.kind == "torsion_spring" and st.n == 2


def tip_body_closed_form(st_bodies, hub, m_p, J1, J2, omega, t):
    """Forward and backward frequencies [Hz] of the rigid tip assembly on the massless cantilever (closed form):
    det(K - w^2 M +- w Omega J_s e2 e2^T) = 0 per whirl direction, K the inverse of the tube-end compliance."""
    EI = t.EI_N_m2
    K = np.linalg.inv(np.array([[L**3 / (3 * EI), L**2 / (2 * EI)], [L**2 / (2 * EI), L / EI]]))
    M = np.zeros((2, 2))
    Js = J1
    for b in list(st_bodies) + [TipBody("propeller", m_p, hub, J2)]:
        M += b.mass_kg * np.array([[1, b.offset_m], [b.offset_m, b.offset_m**2]])
        M[1, 1] += b.transverse_inertia_kg_m2
        Js += b.spin_inertia_kg_m2
    out = []
    for s in (+1, -1):     # forward: gyroscopic stiffening
        # (k11 - w^2 m11)(k22 - w^2 m22 + s w Om Js) - (k12 - w^2 m12)^2 = 0, a quartic in w
        p11, p22, p12 = np.array([-M[0, 0], 0, K[0, 0]]), np.array([-M[1, 1], s * omega * Js, K[1, 1]]), \
            np.array([-M[0, 1], 0, K[0, 1]])
        poly = np.polysub(np.polymul(p11, p22), np.polymul(p12, p12))
        r = np.roots(poly)
        r = np.sort(r[(np.abs(r.imag) < 1e-9) & (r.real > 0)].real)
        out.append(r[0] / (2 * math.pi))
    return out


def test_gyroscopic_split_follows_the_tip_body_closed_form():
    t = tube(density_kg_m3=1e-3)        # a massless tube: the closed form's assumption
    bodies = (TipBody("motor", 0.5, 0.035, 5e-4, 1.5e-4, 5e-5), TipBody("support", 0.3, 0.03, 4.6e-4, 2e-4))
    m_p, J1, J2, hub = 0.12, 880e-6, 446e-6, 0.09
    st = beam_structure(t, bodies, hub, m_p, J2, (0.0,))
    rig = load_rig("flexible_pylon")
    core = replace(build_model(rig, flexible=False).core, support=st, propeller_mass_kg=m_p, J1_kg_m2=J1,
                   J2_kg_m2=J2)
    splits = []
    for rpm in (0.0, 1000.0, 2000.0, 3000.0):
        om = rpm_to_rad_s(rpm)
        M, C, K = core.structural(om)
        from whirlrig.predictions.eigen import SecondOrder, state_matrix
        lam = np.linalg.eigvals(state_matrix(SecondOrder(M, C, K, 0 * M, 0 * M)))
        f = np.sort(lam.imag[lam.imag > 1e-6]) / (2 * math.pi)
        fb, ff = f[0], f[1]
        cf, cb = tip_body_closed_form(bodies, hub, m_p, J1, J2, om, t)
        assert abs(fb / cb - 1) < 1e-4 and abs(ff / cf - 1) < 1e-4
        splits.append(ff - fb)
    assert splits[0] < 1e-4 and all(b > a for a, b in zip(splits, splits[1:]))


def test_timoshenko_shear_is_negligible():
    """Shear adds F L / (k G A) to the tip deflection of a tip force (none for a tip moment): with
    rigid PVC's Poisson ratio ~0.38 (an estimate; the rig file gives none) and a thin tube's
    k ~ 0.53, the first frequency of the estimated tip assembly falls by less than 0.5 %."""
    t = tube()
    G = E / (2 * (1 + 0.38))
    shear = L / (0.53 * G * t.area_m2)
    bend = L**3 / (3 * t.EI_N_m2)
    assert 0.5 * shear / bend < 5e-3


def test_beam_rig_is_the_hardware_as_estimated():
    """The packaged rig's estimated tip bodies add up to the thesis's 0.8 kg; their spin inertia is the drive's
    rotor inertia (one figure for the same parts)."""
    rig = load_rig("flexible_pylon")
    bodies = rig.pylon.tip_bodies
    assert abs(sum(b.mass_kg for b in bodies) - rig.motor.mass_kg) < 1e-9
    assert all(b.estimate for b in bodies)
    spin = sum(b.spin_inertia_kg_m2 for b in bodies)
    assert spin == rig.devices.pwm.motor.rotor_inertia_kg_m2
