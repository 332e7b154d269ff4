"""Model updating of the beam pylon from a ground test (issue 11; thesis Section 6.3).

A ground test (tunnel off, rotor speed stepped from rest to the test speed, taps) measures the
frequencies and damping ratios of the two pylon modes at each rotor speed. Of the beam model's
inputs, those that a drawing cannot give are fitted to them
(:func:`whirlrig.analysis.calibrate.calibrate_pylon` with :class:`BeamUpdate` as the model):

``clamp_stiffness_Nm_rad``
    1 / the root clamp's rotational compliance: the effective root stiffness.
``tip_inertia_scale``
    the tip bodies' transverse inertias about their centres of mass, x nominal.
``spin_inertia_kg_m2``
    the tip bodies' spinning inertia (armature, adapter, magnet support).
``modal_damping_ratio_1``, ``modal_damping_ratio_2``
    damping of the first bending pair and of the higher modes.
``tube_modulus_scale``
    the tube's Young's modulus, x the rig file's (the PVC's modulus is known to tens of percent, and it
    is not the clamp: see below).

**Why the tube's modulus is fitted too** (2026-12-18). A twin whose tube is 30 % softer (``sim.stiffness_scale
= 0.7``: the backward whirl 21 % below the nominal model at 2000 rpm, V_crit 10.29 m/s) was explained by the
five other parameters as a soft clamp and a tip three times as heavy (37 N.m/rad, x2.96, reduced chi2 80),
whose V_crit, 11.05 m/s [10.78, 11.31], missed the truth; a 30 % stiffer one (x1.3) left the fit at its bounds
(chi2 3e3) with no interval. Where the flexibility sits changes the mode's shape at the tip (a rigid rotation
about the clamp against a bent tube), hence the gyroscopic split the ground test measures and the
aerodynamic coupling, so the clamp cannot stand in for the tube. With the modulus fitted the family holds both. The modulus carries a prior, 1 +- 12 % (:data:`MODULUS_PRIOR_REL`,
the project's own uncertainty of the PVC's modulus): without it the valley let a nominal tube be fitted as a
stiffer tube on a softer clamp (the clamp 93 against 250 N.m/rad, 3.6 of its stds off).
The modulus, the clamp and the tip inertia form a shallow valley. What looked like its local minima (from the
nominal start: chi2 5.2, V_crit 10.19 m/s on the x0.7 twin; from others 0.56, 10.295 m/s) was mostly the fit
stopping early: its finite-difference Jacobian read the eigen-solution's rounding as gradient
(:data:`whirlrig.analysis.calibrate.DIFF_STEP`, 2026-12-18). With that fixed the nominal start reaches the
minimum on most synthetic ground tests; :meth:`BeamUpdate.extended_fit` adds four starts in modulus and clamp
stiffness as insurance, and the fit keeps the lowest cost. The modulus is fitted only when the data reject
the five-parameter family (:func:`whirlrig.analysis.calibrate.calibrate_extended`, a likelihood-ratio test at
99 %): on a nominal tube the six-parameter fit's V_crit was still 2.75 of its stds off on 1 of 5 synthetic
ground tests (-1.27 to +0.88 on the others; before the fix 3.1 and 4.6 on 2 of 5), while the five-parameter
fit's is calibrated there. Where the modulus is fitted, its interval holds: on 8 synthetic ground tests of a
x0.7 tube, error over std -0.92 to +0.63 (before the fix -2.47 to +1.81, with half the std).
The tip bodies' own inertia carries a prior too, 1 +- 30 % (:data:`TIP_INERTIA_PRIOR_REL`, why there).

Why the ground test separates them: with the rotor still the pitch and yaw frequencies
fix the ratio of the root stiffness to the tip inertia about the clamp; the gyroscopic split
of the backward and forward whirl against rotor speed grows with (J1 + J_spin) Omega / J_t
(``tests/predictions/test_beam.py`` checks the closed form), which fixes the transverse inertia and,
with the propeller's J1 computed, the spinning remainder; the damping ratios come from the
identified damping. The fitted parameters' covariance is propagated to V_crit by the
linearisation :func:`v_crit_interval`.

**What the interval holds** (measured on the campaign's update, 2026-12-18, before the fit's Jacobian step was
fixed; re-measured since on benchmarks/model_updating.py's 8 twins: error over the fit's std rms 0.86, 8 of 8
fit-only intervals covering, and the campaign's seed 4242: 8 of 8 with the blade term). Inside the fitted family the
fit's covariance is calibrated: on 40 twin variants (seed 777, the campaign's ground test and update) the
error over the propagated std has an rms of 0.93 and 37 of 40 90 % intervals cover; one variant's ground test
repeated with 40 noise seeds gives 1.10 and 37 of 40. The linearisation holds: along 12 directions drawn from one update's
covariance, V_crit(p + d) - V_crit(p) differs from the linear term by at most 0.0007 m/s (5 % of its
sigma), and +-d give equal and opposite changes. The fit already scales its
covariance by the reduced chi-square when that exceeds 1 (the Birge ratio, ``analysis.calibrate``). What the
fit's covariance cannot hold is the model's form: the update fits the *rigid-blade* beam model (the same
quasi-steady aerodynamics) while a rig whose model asks for flexible blades (``rig.model.shape_functions``,
:func:`~.model.uses_flexible_blades`) has flexible blades. With the fitted parameters the flexible-blade
model's V_crit lies 0.05-0.17 m/s above the rigid one on the demonstrator (16 of 16 updates: the
campaign's 8 variants of seed 4242 and benchmarks/model_updating.py's 8), 2-8 times the fit's std, while the
ground test can hardly tell the two apart: at zero wind their pylon modes differ by at most 0.13 % in
frequency and 5e-5 in damping ratio (one update, 1000 and 2000 rpm), about the ground test's one sigma
(0.1 % floor, 2e-4). :meth:`BeamUpdate.model_form` names that term
(:data:`BLADE_MODEL_FORM`): one sigma = |V_crit flexible - V_crit rigid| at the fitted parameters, added in
quadrature to the fit's std (:func:`total_sigma`). Decision: one sigma, not a bound: nothing the ground test
measures says which of the two blade models the rig is nearer (the flexible model's blade inputs are
estimates no measurement here checks), and with one sigma equal to the difference a truth at either model's
V_crit lies inside the 90 % interval (1.645 sigma). The interval stays centred on the fitted (rigid-blade)
model's V_crit. A rig without blade shape functions has no flexible-blade model to compare with, and no term.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Callable, Mapping, Sequence

import numpy as np

from ..base.errors import ModelError
from .eigen import SecondOrder, StateSpace, eigen, state_matrix
from .inputs import PylonInputs, build_structure, pylon_inputs, thesis_damping_ratio
from .modes import pylon_shape, whirl_candidates

__all__ = ["BEAM_PARAMETERS", "BLADE_MODEL_FORM", "ModePoint", "BeamUpdate", "zero_wind_modes", "v_crit_interval",
           "delta_method", "normal_interval", "interval_sigma", "interval_calibration", "total_sigma", "updated_inputs"]

BEAM_PARAMETERS = ("clamp_stiffness_Nm_rad", "tip_inertia_scale", "spin_inertia_kg_m2",
                   "modal_damping_ratio_1", "modal_damping_ratio_2", "tube_modulus_scale")   # the last one: BeamUpdate.extended_fit
#: the prior of the tube's modulus scale: 1 +- 12 % (relative), the project's own uncertainty of the PVC's modulus
#: (rig/studies/uncertainty/flexible_pylon.yaml: rigid PVC spans 2.4-4.1 GPa by grade and temperature)
MODULUS_PRIOR_REL = 0.12
#: the prior of the tip bodies' own transverse inertia scale: 1 +- 30 % (relative). The ground test does not
#: separate it from the clamp stiffness (their fitted correlation 0.999 on the campaign's twins: the
#: rotor-still frequencies fix the root stiffness over the inertia about the clamp, and the bodies' own
#: inertia is a small part of that); once the fit's Jacobian step was fixed (analysis/calibrate.py DIFF_STEP)
#: the fit ran down that valley to 0.2-0.45 of the truth's tip inertia on 5, the clamp low on all 9 rigid-blade
#: twins tried (benchmarks/model_updating.py and its test's), 1.7-3.0 of its stds on 5, V_crit staying within
#: 0.03 m/s; with the prior the clamp and the tip are within 2 stds on the benchmark's 8. An inertia
#: computed from estimated shapes and masses (the rig file's ``estimate: true`` bodies) is known to tens of
#: percent: 30 % says so and lets the data move it where they can.
TIP_INERTIA_PRIOR_REL = 0.3
#: the further starts of the fit (module docstring), besides the nominal one and the five-parameter optimum: the
#: tube's modulus x these, the clamp stiffness x these. Chosen on 7 synthetic ground tests (modulus x0.7-1.3,
#: clamp x0.5-3, tip x0.9-1.2; 2026-12-18) from a 5 x 3 grid, once the Jacobian's step was fixed
#: (analysis/calibrate.py DIFF_STEP): each of these four reached within 1 % of the grid's best cost in 6 or 7 of
#: the 7 (three in all 7), the clamp x1 and x4 starts in 3-6 of 7.
START_MODULUS_SCALES = (0.6, 0.8, 1.25, 1.6)
START_CLAMP_SCALES = (0.25,)
ROTOR_STILL_RPM = 1.0
#: Name of the model-form term of the rigid-blade update of a flexible-blade rig (module docstring).
BLADE_MODEL_FORM = "blade flexibility"


@dataclass(frozen=True)
class ModePoint:
    """A model pylon mode: ``name`` backward / forward (the larger whirl phase is backward) or unknown."""

    name: str
    frequency_hz: float
    damping_ratio: float
    real_part_1_s: float
    phase_deg: float

    @property
    def whirl(self) -> str:
        return self.name


def zero_wind_modes(ss: StateSpace, rotor_still: bool) -> list[ModePoint]:
    """The two pylon (whirl) modes of a state-space model, lower frequency first."""
    sol = eigen(ss.A)
    pos = np.flatnonzero(sol.eigenvalues.imag > 1e-9)
    if pos.size == 0:
        return []
    cand = pos if pos.size == 1 else whirl_candidates(sol, ss.system.M, ss.theta_index, ss.psi_index,
                                                      ss.pylon_indices)
    shapes = {int(j): pylon_shape(sol, int(j), ss.n_dof, ss.theta_index, ss.psi_index) for j in cand}
    cand = sorted(cand, key=lambda j: -shapes[int(j)].phase_deg)
    out = []
    for k, j in enumerate(cand):
        lam = complex(sol.eigenvalues[j])
        name = "unknown" if rotor_still or len(cand) < 2 else ("backward" if k == 0 else "forward")
        out.append(ModePoint(name, lam.imag / (2 * math.pi), -lam.real / abs(lam), lam.real,
                             float(shapes[int(j)].phase_deg)))
    return sorted(out, key=lambda p: p.frequency_hz)


def updated_inputs(inp: PylonInputs, params: Mapping[str, float]) -> PylonInputs:
    """``inp`` with the beam parameters of :data:`BEAM_PARAMETERS` that ``params`` holds."""
    tube = inp.tube
    if "clamp_stiffness_Nm_rad" in params:
        tube = replace(tube, clamp_compliance_rad_N_m=1.0 / float(params["clamp_stiffness_Nm_rad"]))
    if "tube_modulus_scale" in params:
        tube = replace(tube, young_Pa=tube.young_Pa * float(params["tube_modulus_scale"]))
    s_t = float(params.get("tip_inertia_scale", 1.0))
    spin0 = sum(b.spin_inertia_kg_m2 for b in inp.bodies)
    spin = float(params.get("spin_inertia_kg_m2", spin0))
    heaviest = max(range(len(inp.bodies)), key=lambda i: inp.bodies[i].mass_kg)
    bodies = []
    for i, b in enumerate(inp.bodies):
        js = b.spin_inertia_kg_m2 * spin / spin0 if spin0 > 0 else (spin if i == heaviest else 0.0)
        bodies.append(replace(b, transverse_inertia_kg_m2=b.transverse_inertia_kg_m2 * s_t, spin_inertia_kg_m2=js,
                              polar_inertia_kg_m2=max(b.polar_inertia_kg_m2, js)))
    z1, z2 = inp.damping_ratios
    z1 = params.get("modal_damping_ratio_1", z1)
    z2 = params.get("modal_damping_ratio_2", z2)
    return replace(inp, tube=tube, bodies=tuple(bodies), damping_ratios=(z1, z2))


def _sig6(v: float) -> float:
    return float(f"{float(v):.6g}")


class BeamUpdate:
    """``model_fn(params, rpm) -> modes`` at zero wind for the beam model of a rig (rigid blades).

    The propeller's aerodynamic matrices at zero wind depend on the rotor speed and the hub's position
    only, not on the fitted parameters: they are computed once per rotor speed. A rotor speed whose
    zero-wind aerodynamics cannot be evaluated falls back to the structure (noted in ``fallbacks``).
    """

    def __init__(self, view):
        from .model import ModelView

        core = view.core
        if core.structure.kind != "beam":
            raise ModelError("model updating of the beam needs a rig with pylon.model: beam")
        self.view, self.core = view, core
        self._ModelView = ModelView
        self.inputs: PylonInputs | None = None
        self.rig = None
        self._flexible_core = None
        self._aero: dict = {}
        self._struct: dict = {}
        self.fallbacks: list[str] = []

    @classmethod
    def from_rig(cls, rig) -> "BeamUpdate":
        from .model import build_model

        self = cls(build_model(rig, flexible=False))
        self.inputs = pylon_inputs(rig)
        self.rig = rig
        return self

    @property
    def flexible_blades(self) -> bool:
        """The rig's model asks for flexible blades (its blade shape functions): the rigid-blade update leaves
        a model-form error (module docstring)."""
        from .model import uses_flexible_blades

        return self.rig is not None and uses_flexible_blades(self.rig)

    def flexible_model(self, params: Mapping[str, float]):
        """The flexible-blade whirl model of the rig with the parameters set (the same beam structure as
        :meth:`model`; the blade structure is built once)."""
        if self._flexible_core is None:
            from .model import build_model

            self._flexible_core = build_model(self.rig, flexible=True).core
        return self._ModelView(replace(self._flexible_core, support=self.structure(params)), self.view.aero_enabled)

    def model_form(self, params: Mapping[str, float], v_crit_of_model: Callable[[object], float | None],
                   v_rigid: float | None = None) -> dict:
        """The named one-sigma model-form terms of V_crit at ``params`` that the fit's covariance does not hold:
        ``{BLADE_MODEL_FORM: |V_crit flexible - V_crit rigid|}`` when the rig's model has flexible blades
        (NaN where the flexible-blade model has no crossing in the caller's grid), else ``{}``.
        ``v_crit_of_model(model)`` is the caller's V_crit of a model (its grid and rotor speed); ``v_rigid``
        the rigid-blade one when the caller has it."""
        if not self.flexible_blades:
            return {}
        vr = v_crit_of_model(self.model(params)) if v_rigid is None else v_rigid
        vf = v_crit_of_model(self.flexible_model(params))
        ok = vr is not None and vf is not None and math.isfinite(vr) and math.isfinite(vf)
        return {BLADE_MODEL_FORM: abs(float(vf) - float(vr)) if ok else math.nan}

    def nominal(self) -> dict:
        """Starting values: the rig's figures (a rigid clamp starts at 100 E I / L)."""
        inp = self.inputs
        c = inp.tube.clamp_compliance_rad_N_m
        z1, z2 = inp.damping_ratios
        if z1 is None:
            z1 = thesis_damping_ratio(inp, self.core.propeller_mass_kg, self.core.J2_kg_m2)
        return {"clamp_stiffness_Nm_rad": 1.0 / c if c > 0 else 100.0 * inp.tube.EI_N_m2 / inp.tube.length_m,
                "tip_inertia_scale": 1.0,
                "spin_inertia_kg_m2": max(sum(b.spin_inertia_kg_m2 for b in inp.bodies), 1e-6),
                "modal_damping_ratio_1": float(z1), "modal_damping_ratio_2": float(z1 if z2 is None else z2)}

    def extended_fit(self, x0: Mapping[str, float] | None = None) -> dict:
        """The keyword arguments of ``calibrate_extended`` for this family (module docstring): ``extra``, the
        parameter fitted when the data reject the family without it (the tube's modulus scale, at 1);
        ``priors``, its prior 1 +- :data:`MODULUS_PRIOR_REL` and the tip inertia's 1 +- :data:`TIP_INERTIA_PRIOR_REL`
        (both fits); ``starts``, further starting points with the
        modulus and the clamp stiffness on the grid :data:`START_MODULUS_SCALES` x :data:`START_CLAMP_SCALES`
        around ``x0`` (default :meth:`nominal`), the other parameters at ``x0``; ``label``, its words in the
        update's reason."""
        extra = {"tube_modulus_scale": 1.0}
        at = {**extra, **(self.nominal() if x0 is None else x0)}
        starts = [dict(at, tube_modulus_scale=at["tube_modulus_scale"] * e,
                       clamp_stiffness_Nm_rad=at["clamp_stiffness_Nm_rad"] * c)
                  for e in START_MODULUS_SCALES for c in START_CLAMP_SCALES if (e, c) != (1.0, 1.0)]
        priors = {"tube_modulus_scale": (1.0, MODULUS_PRIOR_REL), "tip_inertia_scale": (1.0, TIP_INERTIA_PRIOR_REL)}
        return {"extra": extra, "starts": starts, "priors": priors,
                "label": "the tube's modulus"}

    def rig_values(self, params: Mapping[str, float]) -> dict:
        """The rig file's ``pylon`` keys of the fitted parameters (6 significant digits): the tube's material
        with its fitted modulus, the clamp compliance, the modal damping ratios and the tip bodies with their
        fitted transverse and spin inertias. ``whirl calibrate`` writes them into the rig file; a campaign's ground test attaches
        the rig with them to its recording (``rig.updated.yaml``)."""
        inp = updated_inputs(self.inputs, params)
        bodies = [{"name": b.name, "mass_kg": b.mass_kg, "offset_m": b.offset_m,
                   "transverse_inertia_kg_m2": _sig6(b.transverse_inertia_kg_m2),
                   "polar_inertia_kg_m2": _sig6(b.polar_inertia_kg_m2),
                   "spin_inertia_kg_m2": _sig6(b.spin_inertia_kg_m2), "estimate": b.estimate}
                  for b in inp.bodies]
        out = {}
        if "tube_modulus_scale" in params and self.rig is not None:
            from ..base.schema import plain_data

            material = dict(plain_data(self.rig.pylon.material))
            material["young_Pa"] = _sig6(inp.tube.young_Pa)
            out["material"] = material
        return out | {"clamp_compliance_rad_N_m": _sig6(1.0 / float(params["clamp_stiffness_Nm_rad"])),
                "modal_damping_ratio_1": _sig6(inp.damping_ratios[0]),
                "modal_damping_ratio_2": _sig6(inp.damping_ratios[1]),
                "tip_bodies": bodies}

    def structure(self, params: Mapping[str, float]):
        key = tuple(sorted((k, float(v)) for k, v in params.items()))
        st = self._struct.get(key)
        if st is None:
            st = build_structure(updated_inputs(self.inputs, params), self.core.propeller_mass_kg, self.core.J2_kg_m2)
            if len(self._struct) > 256:
                self._struct.clear()
            self._struct[key] = st
        return st

    def model(self, params: Mapping[str, float]):
        """The whirl model (rigid blades) with the parameters set."""
        return self._ModelView(replace(self.core, support=self.structure(params)), self.view.aero_enabled)

    def _aero_at(self, rpm: float, omega: float, n: int):
        key = round(float(rpm), 1)
        got = self._aero.get(key)
        if got is None:
            try:
                Ca, Ka, _ = self.core.aero(0.0, omega)
                if not (np.all(np.isfinite(Ca)) and np.all(np.isfinite(Ka))):
                    raise ModelError("aerodynamic matrices not finite")
            except (ModelError, ValueError, ArithmeticError, np.linalg.LinAlgError) as err:
                self.fallbacks.append(f"{rpm:.0f} rpm: no aerodynamics at zero wind ({err}); structure only")
                Ca = Ka = np.zeros((n, n))
            got = self._aero[key] = (Ca, Ka)
        return got

    def __call__(self, params: Mapping[str, float], rpm: float) -> list[ModePoint]:
        model = self.model(params)
        still = rpm < ROTOR_STILL_RPM
        omega = max(float(rpm), 0.0) * math.pi / 30.0
        M, C, K = model.core.structural(omega)
        n = M.shape[0]
        Ca, Ka = (np.zeros((n, n)), np.zeros((n, n))) if still else self._aero_at(rpm, omega, n)
        sys = SecondOrder(M, C, K, Ca, Ka)
        ss = StateSpace(state_matrix(sys), n, model.theta_index, model.psi_index, 0.0, omega, sys,
                        model.pylon_indices)
        return zero_wind_modes(ss, still)


def delta_method(fn: Callable[[Mapping[str, float]], Sequence[float]], params: Mapping[str, float],
                 names: Sequence[str], covariance: np.ndarray, y0: Sequence[float] | None = None):
    """``fn(params)`` (a vector) and its std, linearised in the fitted parameters ``names``.

    G[:, k] = (fn(p + h_k e_k) - fn(p)) / h_k with h_k the parameter's one-sigma std (the scale over
    which the covariance speaks); Var = diag(G Cov G^T). ``y0`` is ``fn(params)`` when the caller has
    it. Returns (y0, std); an element whose perturbed value is not finite has std NaN.
    """
    y0 = np.asarray(fn(params) if y0 is None else y0, float)
    G = np.zeros((y0.size, len(names)))
    for k, n in enumerate(names):
        h = math.sqrt(max(float(covariance[k, k]), 0.0))
        h = max(h, 1e-4 * abs(float(params[n])) + 1e-12)
        p = dict(params)
        p[n] = float(params[n]) + h
        G[:, k] = (np.asarray(fn(p), float) - y0) / h
    var = np.einsum("ik,kl,il->i", G, np.asarray(covariance, float), G)
    std = np.sqrt(np.maximum(var, 0.0))
    std[~np.all(np.isfinite(G), axis=1)] = np.nan
    return y0, std


def total_sigma(sigma_fit: float | None, model_form: Mapping[str, float] | None = None) -> float | None:
    """The fit's std and the named one-sigma model-form terms added in quadrature (independent errors);
    None when any is missing or not finite (an interval that cannot say what it holds is not given)."""
    if sigma_fit is None:
        return None
    terms = [float(sigma_fit)] + [float(x) for x in (model_form or {}).values()]
    if not all(math.isfinite(x) for x in terms):
        return None
    return math.sqrt(sum(x * x for x in terms))


def v_crit_interval(v_crit_of: Callable[[Mapping[str, float]], float | None], params: Mapping[str, float],
                    names: Sequence[str], covariance: np.ndarray, level: float = 0.90,
                    model_form: Mapping[str, float] | None = None):
    """V_crit at ``params`` and its two-sided ``level`` interval, linearised in the fitted parameters
    (:func:`delta_method`), with the named one-sigma ``model_form`` terms (e.g. :meth:`BeamUpdate.model_form`)
    added in quadrature (:func:`total_sigma`); the interval is V +- z sigma_V (normal). Returns
    (v, sigma, (lo, hi)) or (v, None, None) where a perturbed model has no crossing in the grid."""
    v0 = v_crit_of(params)
    if v0 is None or covariance is None:
        return v0, None, None

    def vec(p):
        v = v_crit_of(p)
        return [math.nan if v is None else v]

    _, s = delta_method(vec, params, names, covariance, y0=[v0])
    sigma = total_sigma(float(s[0]), model_form)
    if sigma is None:
        return v0, None, None
    return v0, sigma, normal_interval(v0, sigma, level)


def _z(level: float) -> float:
    """The two-sided ``level`` quantile of the standard normal (1.645 at 90 %)."""
    from scipy.stats import norm

    return float(norm.ppf(0.5 + level / 2))


def normal_interval(v: float | None, sigma: float | None, level: float = 0.90) -> tuple | None:
    """The two-sided ``level`` interval v +- z sigma of a normal estimate (None without v or sigma)."""
    if v is None or sigma is None or not math.isfinite(sigma):
        return None
    z = _z(level)
    return (v - z * sigma, v + z * sigma)


def interval_sigma(interval: Sequence[float], level: float = 0.90) -> float:
    """The std a :func:`normal_interval` of ``level`` stands for: its half-width over z."""
    lo, hi = interval
    return (float(hi) - float(lo)) / (2 * _z(level))


def interval_calibration(errors: Sequence[float], intervals: Sequence[Sequence[float]], level: float = 0.90) -> dict:
    """How well intervals of estimates with known ``errors`` (estimate - truth) say their uncertainty: the mean
    half-width and the rms of error over the std each interval stands for (:func:`interval_sigma`; 1 for
    calibrated normal intervals, below 1 for intervals wider than the errors). None without any interval."""
    if len(errors) == 0:
        return {"mean_half_width_m_s": None, "error_over_std_rms": None}
    sig = np.array([interval_sigma(iv, level) for iv in intervals])
    err = np.asarray(errors, float)
    return {"mean_half_width_m_s": float(np.mean(sig * _z(level))), "error_over_std_rms": float(np.sqrt(np.mean((err / sig) ** 2)))}