"""Unsteady blade-section lift: Theodorsen's lift deficiency in the rotating frame (thesis Section 6.3).

The quasi-steady model (Appendix A) lets the circulatory lift follow the section's
angle of attack at once. A section of semi-chord b at relative speed u0 whose angle of
attack oscillates at nu sees the reduced frequency k = nu b / u0, and its circulatory
lift is C(k) times the quasi-steady one (Theodorsen 1935):

    C(k) = H1(k) / (H1(k) + i H0(k)),   H_n = Hankel functions of the second kind.

Decisions (pinned by tests/predictions/test_unsteady.py):

* What C(k) acts on. The section force perturbation splits into (a) the change of the
  circulatory lift with the angle of attack, q a_l u0 [u_P, 0, u_T] d alpha (rank one:
  Z_alpha = -q a_l / u0 [u_P, 0, u_T]^T [u_P, 0, u_T] in the blade axes of
  ``rigid.section_derivatives``), and (b) the rotation and dynamic-pressure change of
  the steady lift and the drag. Only (a) has a lift deficiency; (b) is kinematic.
* Which frequency. A whirl of the hub at omega (fixed frame) reaches a blade turning at
  Omega as a once-per-revolution angle of attack at Omega + omega (backward whirl) or
  Omega - omega (forward). For omega < Omega both rotating-frame components turn against
  the rotor's spin; a time lag of the blade lift by arg C / nu then turns the hub force
  (complex, spin-positive in the rotor plane) by conj(C) / |C|: the hub force and moment
  rows (y, z) become Re C (.) - Im C J (.) with J the quarter turn in the spin sense.
  This is a constant real operator, so the model stays a constant-coefficient system.
  C is evaluated at nu = Omega + omega_ref, omega_ref the first structural frequency of the
  non-rotating system (near the backward whirl, the critical mode); the forward whirl sees
  nu = Omega - omega_f instead (the test reports the difference of C).
* Loewy's returning wake is not built: in axial flow the wake layers of successive
  blades pass h = 2 pi (V + V_a) / (N Omega b), about 8 semi-chords, apart at 0.75 R; its
  correction is not estimated here.
* Only the rigid-blade model takes the option; the flexible-blade model's blade rows would
  need the deficiency per blade coordinate (not built: blade flexibility moves V_crit by 0.06 m/s).
"""

from __future__ import annotations

from typing import Callable

import numpy as np
from scipy.special import hankel2

from ..base.errors import ModelError
from .rigid import hub_aero_matrices, section_derivatives
from .sections import SteadyInflow

__all__ = ["theodorsen", "circulatory_derivatives", "unsteady_hub_aero_matrices", "hub_aero_fn", "blade_aero_fn",
           "reduced_frequency"]

#: quarter turn in the rotor plane, spin-positive (the propeller spins about -x1: from z1 towards y1),
#: on the (y, z) components
_J = np.array([[0.0, 1.0], [-1.0, 0.0]])


def theodorsen(k) -> np.ndarray:
    """Theodorsen's function C(k) for reduced frequencies k >= 0 (C(0) = 1, C(inf) = 1/2)."""
    k = np.asarray(k, dtype=float)
    out = np.ones(k.shape, dtype=complex)
    big = k > 1e-12
    kk = k[big]
    h1, h0 = hankel2(1, kk), hankel2(0, kk)
    out[big] = h1 / (h1 + 1j * h0)
    return out


def reduced_frequency(inflow: SteadyInflow, nu_rad_s: float) -> np.ndarray:
    """k = nu b / u0 at each station, b = c / 2."""
    u0 = np.hypot(inflow.u_p_m_s, inflow.u_t_m_s)
    return float(nu_rad_s) * 0.5 * inflow.chord_m / u0


def circulatory_derivatives(inflow: SteadyInflow) -> np.ndarray:
    """Z_alpha (n, 3, 3): the part of ``section_derivatives``'s Z due to the angle of attack alone."""
    q = 0.5 * inflow.density_kg_m3 * inflow.chord_m
    u0 = np.hypot(inflow.u_p_m_s, inflow.u_t_m_s)
    d = np.zeros((inflow.r_m.shape[0], 3))
    d[:, 0], d[:, 2] = inflow.u_p_m_s, inflow.u_t_m_s
    return -(q * inflow.lift_slope_1_rad / u0)[:, None, None] * d[:, :, None] * d[:, None, :]


def _rotate_rows(X: np.ndarray) -> np.ndarray:
    """J applied to the (y, z) rows of the force and of the moment of a 6-row centre matrix."""
    out = np.zeros_like(X)
    for rows in ((1, 2), (4, 5)):
        out[list(rows)] = _J @ X[list(rows)]
    return out


def unsteady_hub_aero_matrices(inflow: SteadyInflow, weights_m, n_blades: int, v_m_s: float,
                               nu_rad_s: float):
    """``hub_aero_matrices`` with Theodorsen's deficiency on the circulatory lift at rotating-frame
    frequency ``nu_rad_s`` (module docstring). Returns Cf, Kf, F_stat."""
    Z, _ = section_derivatives(inflow)
    Za = circulatory_derivatives(inflow)
    C = theodorsen(reduced_frequency(inflow, nu_rad_s))
    rest = hub_aero_matrices(inflow, weights_m, n_blades, v_m_s, Z=Z - Za)      # with the steady-load terms
    steady = hub_aero_matrices(inflow, weights_m, n_blades, v_m_s, Z=np.zeros_like(Z))[1]
    re = hub_aero_matrices(inflow, weights_m, n_blades, v_m_s, Z=C.real[:, None, None] * Za)
    im = hub_aero_matrices(inflow, weights_m, n_blades, v_m_s, Z=C.imag[:, None, None] * Za)
    Cf = rest[0] + re[0] - _rotate_rows(im[0])
    Kf = rest[1] + (re[1] - steady) - _rotate_rows(im[1] - steady)
    return Cf, Kf, rest[2]


def hub_aero_fn(option: str, omega_ref_rad_s: float | None = None) -> Callable | None:
    """The centre-load function of the rigid-blade model for ``aero.unsteady_lift`` (None: quasi-steady).
    ``omega_ref_rad_s``: the whirl frequency in the fixed frame (None: set by the model from its structure)."""
    if option == "quasi_steady":
        return None
    if option != "theodorsen":
        raise ModelError(f"unknown aero.unsteady_lift {option!r}")

    def fn(inflow, weights, n_blades, v, omega, omega_ref=omega_ref_rad_s):
        return unsteady_hub_aero_matrices(inflow, weights, n_blades, v, omega + (omega_ref or 0.0))

    fn.needs_reference = omega_ref_rad_s is None
    return fn


def blade_aero_fn(option: str):
    """The flexible-blade model's blade aerodynamics for ``aero.unsteady_lift`` (None: quasi-steady)."""
    if option == "quasi_steady":
        return None
    raise ModelError(f"aero.unsteady_lift: {option} is built for the rigid-blade model only "
                     "(use --rigid-blades, or set model.shape_functions to zero)")
