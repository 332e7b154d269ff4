"""The campaign's model: the prediction with its taps sized in force, and the ground test's model update.

:class:`CampaignModel` is the runner's predictor (``ComputePrediction -> PredictionSummary``, PREFLIGHT) and
model updater (``update(UpdateModel, prior) -> ModelUpdate``, UPDATE_MODEL) for one rig and plan. It glues
the pure cores (:mod:`whirlrig.predictions`, :mod:`whirlrig.analysis.calibrate`) together; no I/O.

**Taps sized in force** (issue 11). With every prediction come the predicted responses of a tap of
1 N.m.s at each planned test point (the tunnel speeds at the test rpm, and each ground-test rpm with the
tunnel off), band-passed and windowed as the acceleration interlock sees them
(:func:`whirlrig.predictions.taps.predicted_tap_peak`). The response is linear in the impulse, so the
machine lowers a tap until its predicted peak and RMS stay within ``max_response_fraction`` of the limits
(:func:`whirlrig.procedures.decisions.tap_impulse`). The fraction covers what the prediction does not know
(the twin's or the real rig's truth differs from it by tens of percent before the ground test; the
ambient response adds to the tap's): 0.5 by default.

**The ground test updates the structural model** (issue 11; thesis Section 6.3). Whatever the prior
prediction's pylon model (the thesis's torsion spring by default), the update fits the *beam* model of the
tube with the rig file's tip bodies (:class:`whirlrig.predictions.updating.BeamUpdate`): clamp stiffness,
tip and spin inertia, modal damping, to the ground test's identified pylon modes at every rotor speed
(:func:`whirlrig.analysis.calibrate.calibrate_pylon`). Each measured mode is paired with the nominal beam
model's mode nearest in frequency (within 30 %) at that rpm, as ``whirl calibrate`` does; with the rotor
still the two pylon modes of a round tube coincide and one is kept. The updated model then predicts
V_crit with a 90 % interval propagated from the fit's covariance
(:func:`whirlrig.predictions.updating.delta_method`; the whirl modes' frequency and damping get their
std the same way) and widened by the model-form terms the fit cannot see, in quadrature
(:meth:`whirlrig.predictions.updating.BeamUpdate.model_form`: the flexible- against the rigid-blade V_crit
of a rig whose model has flexible blades), the whirl modes the identification bands and the
mode picking use, and the taps.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..base.errors import ModelError, RigError
from .commands import (ComputePrediction, ModelUpdate, PredictedTap, PredictionSummary, UpdateModel)

__all__ = ["CampaignModel", "tap_points"]

#: A measured ground-test mode is paired with a model mode at most this far in frequency (relative).
PAIR_WINDOW_REL = 0.3
#: Below this rotor speed [rpm] the rotor counts as still (predictions.updating.ROTOR_STILL_RPM).
STILL_RPM = 1.0


def tap_points(plan) -> list[tuple[float, float]]:
    """(tunnel speed [m/s], rotor speed [rpm]) of every planned excitation: the ground test's rotor speeds
    with the tunnel off, then the tunnel speeds at the test rpm."""
    pts = [(0.0, float(st.rpm if st.rpm is not None else plan.rotor_speed_rpm)) for st in plan.ground_steps]
    pts += [(float(st.v_m_s), float(plan.rotor_speed_rpm)) for st in plan.steps]
    return list(dict.fromkeys(pts))


class CampaignModel:
    """Predictor and model updater of a campaign (module docstring).

    Parameters
    ----------
    rig : validated rig (``load_rig``); its prediction model is the prior
    plan : Plan
    step_m_s : speed step of the predicted curves [m/s]
    """

    def __init__(self, rig, plan, step_m_s: float = 0.25):
        self.rig, self.plan, self.step_m_s = rig, plan, float(step_m_s)
        self._model = None
        self._rigid = None
        self.notes: list[str] = []

    # ------------------------------------------------------------------ PREFLIGHT: the prior prediction
    def model(self):
        if self._model is None:
            from ..predictions.model import build_model

            self._model = build_model(self.rig)
        return self._model

    def tap_model(self):
        """The rigid-blade model of the rig (taps: the whirl modes' response differs from the flexible-blade
        model's by 0.3 % at 7 m/s on the demonstrator, at a twentieth of the cost)."""
        if self._rigid is None:
            from ..predictions.model import build_model

            self._rigid = build_model(self.rig, flexible=False)
        return self._rigid

    def structure_model(self):
        """The rig's structural model without aerodynamics (the tap with the rotor still, tunnel off)."""
        if getattr(self, "_structure", None) is None:
            from ..predictions.model import build_model

            self._structure = build_model(self.rig, flexible=False, aero=False)
        return self._structure

    def __call__(self, cmd: ComputePrediction) -> PredictionSummary:
        return self.summary(self.model(), cmd.v_m_s, cmd.rpm, tap_model=self.tap_model())

    def summary(self, model, v_range, rpm: float, *, updated: bool = False, interval=None,
                name: str | None = None, tap_model=None, pred=None, mode_stds=None) -> PredictionSummary:
        """The prediction of ``model`` over ``v_range`` = (low, high) at ``rpm`` (``pred`` when already
        computed on that grid), with the planned taps; ``mode_stds``: {name: (frequency std, damping std)}
        on the grid, the updated prediction's own uncertainty."""
        from ..predictions.model import rpm_to_rad_s
        from ..predictions.predict import predict
        from .assess import prediction_from_result

        lo, hi = float(v_range[0]), float(v_range[-1])
        grid = np.arange(lo, hi + 0.5 * self.step_m_s, self.step_m_s)
        s = prediction_from_result(pred if pred is not None else predict(model, grid, rpm_to_rad_s(rpm), rpm=rpm), rpm)
        if mode_stds:
            s = replace(s, modes=tuple(replace(m, frequency_std_hz=np.interp(m.v_m_s, grid, mode_stds[m.name][0]),
                                               damping_std=np.interp(m.v_m_s, grid, mode_stds[m.name][1]))
                                       if m.name in mode_stds else m for m in s.modes))
        return replace(s, model=name or s.model, updated=updated, v_crit_interval_m_s=interval,
                       taps=self.taps(model if tap_model is None else tap_model))

    def taps(self, model) -> tuple:
        """The predicted response of a 1 N.m.s tap at every planned point (a point the model cannot
        evaluate is left out: its taps stay as planned)."""
        from ..predictions.taps import predicted_tap_peak

        lim, exc = self.plan.limits, self.plan.steps[0].excitation
        out = []
        for v, rpm in tap_points(self.plan):
            still = v == 0.0 and rpm < STILL_RPM      # no air, no rotor: the structure alone
            try:
                r = predicted_tap_peak(self.structure_model() if still else model, v, rpm * math.pi / 30.0, 1.0,
                                       axis=exc.axis,
                                       band_hz=tuple(lim.accel_band_hz), window_s=lim.accel_window_s)
            except (ModelError, ValueError, ArithmeticError, np.linalg.LinAlgError) as err:
                self.notes.append(f"no tap prediction at {v:g} m/s, {rpm:g} rpm: {err}")
                continue
            if math.isfinite(r.peak_rad_s2) and math.isfinite(r.rms_rad_s2):
                out.append(PredictedTap(v, rpm, r.peak_rad_s2, r.rms_rad_s2))
        return tuple(out)

    # ------------------------------------------------------------------ UPDATE_MODEL: the ground test
    def beam_rig(self):
        """The rig with ``pylon.model: beam`` (the tube and its tip bodies as the rig file describes them)."""
        if self.rig.pylon.get("model") == "beam":
            return self.rig
        from ..base.config import rig_from_dict
        from ..base.schema import plain_data

        d = plain_data(self.rig.to_dict())
        d["pylon"]["model"] = "beam"
        d["pylon"].pop("stiffness_pitch_Nm_rad", None)
        d["pylon"].pop("stiffness_yaw_Nm_rad", None)
        src = str(self.rig.get("_source", "<rig>"))
        return rig_from_dict(d, f"{src} (pylon.model: beam, for the ground test's update)")

    def update(self, cmd: UpdateModel, prior: PredictionSummary | None) -> ModelUpdate:
        """Fit the beam model to the ground test's assessments and re-predict (module docstring)."""
        from ..analysis.calibrate import calibrate_extended
        from ..predictions.updating import BeamUpdate

        try:
            upd = BeamUpdate.from_rig(self.beam_rig())
        except (ModelError, RigError, ValueError) as err:
            return ModelUpdate(cmd.request_id, prior, None, error=f"the beam model cannot be built: {err}")
        x0 = upd.nominal()
        points, why = self.ground_points(cmd.assessments, upd, x0)
        if why:
            return ModelUpdate(cmd.request_id, prior, None, error=why)
        try:
            res = calibrate_extended(points, upd, x0, **upd.extended_fit(x0))
            model = upd.model(res.params)
            grid = np.arange(float(cmd.v_m_s[0]), float(cmd.v_m_s[-1]) + 0.5 * self.step_m_s, self.step_m_s)
            base, sigma, interval, stds, terms = _updated_prediction(upd, res, cmd.rpm, grid)
            new = self.summary(model, cmd.v_m_s, cmd.rpm, updated=True, interval=interval,
                               name="beam (updated from the ground test)", pred=base, mode_stds=stds)
        except (ModelError, ValueError, ArithmeticError, np.linalg.LinAlgError) as err:
            return ModelUpdate(cmd.request_id, prior, None, error=f"the update failed: {type(err).__name__}: {err}")
        compare = _compare(points, upd, x0, res.params)
        reason = _reason(prior, new, compare, res, sigma, terms)
        return ModelUpdate(cmd.request_id, prior, new, reason=reason, parameters=dict(res.params),
                           parameters_std=dict(res.params_std), points=tuple(compare),
                           reduced_chi2=None if not math.isfinite(res.reduced_chi2) else float(res.reduced_chi2),
                           rig_yaml=self.updated_rig_yaml(upd, res.params, reason))

    def updated_rig_yaml(self, upd, params, reason: str) -> str:
        """The rig description with the ground test's fitted beam (``BeamUpdate.rig_values``), as YAML: the
        recording's ``rig.updated.yaml``, which ``whirl analyze`` predicts with and which the next campaign
        can take as its ``--rig``."""
        import yaml

        from ..base.schema import plain_data

        d = plain_data(self.beam_rig().to_dict())
        d["pylon"].update(upd.rig_values(params))
        src = str(self.rig.get("_source", "<rig>"))
        head = (f"# {src}, pylon.model: beam, updated from the campaign's ground test (whirl run).\n"
                + "".join(f"# {line}\n" for line in reason.splitlines() if line.strip()))
        return head + yaml.safe_dump(d, sort_keys=False, default_flow_style=False)

    @staticmethod
    def ground_points(assessments, upd, x0) -> tuple[list, str]:
        """The ground test's measured pylon modes per rotor speed, paired with the nominal beam model's."""
        from ..analysis.calibrate import GroundTestPoint

        points = []
        for a in assessments:
            if a.error or not a.modes or a.rpm is None or not math.isfinite(a.rpm):
                continue
            rpm = max(float(a.rpm), 0.0)
            if rpm < STILL_RPM * 30:            # the tachometer reads nothing useful near rest: the rotor is still
                rpm = 0.0
            chosen = []
            for p in upd(x0, rpm):
                cands = [m for m in a.modes if m not in chosen and math.isfinite(m.frequency_hz)
                         and abs(m.frequency_hz - p.frequency_hz) <= PAIR_WINDOW_REL * p.frequency_hz]
                if cands:
                    chosen.append(min(cands, key=lambda m: abs(m.frequency_hz - p.frequency_hz)))
            if chosen:
                points.append(GroundTestPoint(rpm, tuple(sorted(chosen, key=lambda m: m.frequency_hz))))
        if not points:
            return [], "no ground-test step identified a pylon mode near the beam model's"
        if all(p.rpm < STILL_RPM for p in points):
            return [], ("the ground test has no rotor-speed step with an identified mode: the stiffness cannot be "
                        "told from the inertia, nor the spin from the transverse inertia")
        return points, ""


def _updated_prediction(upd, res, rpm: float, grid):
    """The updated model's prediction over ``grid`` with its uncertainty, linearised in the fitted
    parameters (:func:`whirlrig.predictions.updating.delta_method`, one prediction per parameter): (the
    prediction, V_crit's std, its 90 % interval, {whirl mode: (frequency std, damping std) on the grid}).
    The mode stds let the step's model-mismatch check compare the measured mode with the prediction in the
    std of their difference (``analysis.step``)."""
    from ..predictions.model import rpm_to_rad_s
    from ..predictions.predict import predict
    from ..predictions.updating import delta_method, normal_interval, total_sigma

    names = ("backward", "forward")
    base = predict(upd.model(res.params), grid, rpm_to_rad_s(rpm), rpm=rpm)

    def vec(pr):
        out = [math.nan if pr.v_crit_m_s is None else pr.v_crit_m_s]
        for n in names:
            try:
                m = pr.mode(n)
            except KeyError:
                out += [math.nan] * (2 * grid.size)
                continue
            out += list(np.interp(grid, m.v_m_s, m.frequency_hz)) + list(np.interp(grid, m.v_m_s, m.damping_ratio))
        return np.asarray(out, float)

    if res.covariance is None:
        return base, None, None, {}, {}
    y0, std = delta_method(lambda p: vec(predict(upd.model(p), grid, rpm_to_rad_s(rpm), rpm=rpm)),
                           res.params, res.fitted, res.covariance, y0=vec(base))
    # vec's layout: V_crit, then per whirl mode its frequency and its damping on the grid
    y_modes, s_modes = y0[1:].reshape(len(names), 2, grid.size), std[1:].reshape(len(names), 2, grid.size)
    stds = {name: (s_modes[k, 0], s_modes[k, 1]) for k, name in enumerate(names) if np.all(np.isfinite(y_modes[k]))}
    sigma = float(std[0]) if base.v_crit_m_s is not None and math.isfinite(std[0]) else None
    # V_crit's interval also holds the model-form terms the fit cannot see (predictions.updating: the
    # rigid-blade update of a flexible-blade rig), in quadrature; the mode stds stay the fit's own
    forms = {} if sigma is None else upd.model_form(
        res.params, lambda m: predict(m, grid, rpm_to_rad_s(rpm), rpm=rpm).v_crit_m_s, base.v_crit_m_s)
    total = total_sigma(sigma, forms)
    return base, total, normal_interval(base.v_crit_m_s, total), stds, {"fit": sigma, **forms}


def _compare(points, upd, x0, params) -> list[dict]:
    """Per rotor speed: each measured mode against the nominal and the updated beam model's nearest mode."""
    out = []
    for p in points:
        before, after = upd(x0, p.rpm), upd(params, p.rpm)
        for m in p.modes:
            b = min(before, key=lambda q: abs(q.frequency_hz - m.frequency_hz))
            u = min(after, key=lambda q: abs(q.frequency_hz - m.frequency_hz))
            out.append({"rpm": p.rpm, "mode": m.name, "measured_hz": m.frequency_hz,
                        "measured_damping_ratio": m.damping_ratio, "nominal_hz": b.frequency_hz,
                        "updated_hz": u.frequency_hz, "updated_damping_ratio": u.damping_ratio})
    return out


def _reason(prior, new, compare, res, sigma, terms=None) -> str:
    """Why the prediction changed, in words: what the ground test measured against the nominal beam model,
    and what was fitted."""
    worst = max(compare, key=lambda c: abs(c["measured_hz"] / c["nominal_hz"] - 1.0))
    p = res.params
    fitted = (f"clamp stiffness {p['clamp_stiffness_Nm_rad']:.1f} N.m/rad, tip inertia x{p['tip_inertia_scale']:.3f}, "
              f"spin inertia {p['spin_inertia_kg_m2']:.2e} kg.m2, modal damping {100 * p['modal_damping_ratio_1']:.2f} / "
              f"{100 * p['modal_damping_ratio_2']:.2f} %"
              + (f", tube modulus x{p['tube_modulus_scale']:.3f}" if "tube_modulus_scale" in p else ""))
    vc = "none in range" if new.v_crit_m_s is None else f"{new.v_crit_m_s:.2f} m/s"
    was = "" if prior is None or prior.v_crit_m_s is None else f" (prior {prior.model or 'prediction'} model: " \
                                                            f"{prior.v_crit_m_s:.2f} m/s)"
    return (f"{len({c['rpm'] for c in compare})} ground-test rotor speeds, {len(compare)} modes: measured "
            f"{worst['measured_hz']:.3f} Hz at {worst['rpm']:.0f} rpm against {worst['nominal_hz']:.3f} Hz of the "
            f"nominal beam model ({100 * (worst['measured_hz'] / worst['nominal_hz'] - 1):+.1f} %); fitted {fitted} "
            f"(reduced chi2 {res.reduced_chi2:.2g}{'; ' + res.extension if res.extension else ''}); "
            f"the updated beam model's V_crit {vc}{was}"
            + ("" if sigma is None else f", std {sigma:.2f} m/s" + _terms_text(terms)))


NAMES = {"fit": "the fit's covariance"}


def _terms_text(terms) -> str:
    """``(fit's covariance 0.012, blade flexibility 0.076 m/s)``: what V_crit's std holds."""
    if not terms or set(terms) == {"fit"}:
        return " from the fit's covariance"
    parts = [f"{NAMES.get(k, k)} {v:.3f}" for k, v in terms.items() if v is not None]
    return " (" + ", ".join(parts) + " m/s, in quadrature)"
