"""Offline analysis of a recorded run: :func:`analyze` (``whirl analyze``'s pipeline, for notebooks too).

For every acquisition window of a :class:`~whirlrig.rig.recorded.Recording` (one per tunnel-speed
step, more when a step was held) :func:`analyze`

1. takes the pylon pitch and yaw accelerations, the tunnel speed and the rotor speed of the
   window (:meth:`Recording.steps`; an unfinished file reads like a finished one);
2. predicts the whirl modes at the measured speed and rpm from the rig description stored in
   the recording (``rig.yaml`` attachment; ``rig=`` overrides it);
3. re-assesses the window from the raw signals with the live run's own step assessment
   (:func:`whirlrig.analysis.step.assess_step`: identification with the measured rpm, the sim
   taps' times of the recording's plan and the prediction; the mode of each whirl tag nearest
   it), keeps the run's own result of that window next to it when the recording holds one
   (``/procedure/assessment``), and compares every mode with the prediction
   (:func:`whirlrig.analysis.compare.compare_with_prediction`);
4. extrapolates the flutter speed from the last window of each step at the run's rotor speed
   (:func:`whirlrig.analysis.extrapolate.extrapolate_flutter`: model-informed on the predicted
   backward curve, with the Zimmerman-Weissenburger margin as its check);
5. predicts the modes over the speed range at the run's rotor speed.

It returns a :class:`RecordingAnalysis` (typed, with ``to_json``); the report is written from it
(:func:`whirlrig.rig.report.write_analysis_report`). The prediction helpers
(:func:`predicted_modes_at`, :func:`pylon_modes`, :func:`band_from_predictions`) serve the
calibration too (:mod:`whirlrig.rig.calibration`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..base.errors import ConfigError, ModelError, RigError
from ..predictions.updating import ModePoint
from .recorded import MIN_WINDOW_S, Recording, StepRecord
from .recording import ROTOR_STILL_RPM, TUNNEL_OFF_M_S

__all__ = ["PredictedPoint", "StepAnalysis", "RecordingAnalysis", "analyze", "assess_window", "identify_step", "predicted_modes_at",
           "pylon_modes", "band_from_predictions", "clean_json"]


@dataclass(frozen=True)
class PredictedPoint(ModePoint):
    """A predicted pylon mode at one operating point (eigenvalue of ``model.state_space(V, Omega)``).

    ``name`` is ``backward``/``forward`` (the larger whirl phase Delta is the backward mode, as in
    :func:`whirlrig.predictions.predict.predict`), or ``unknown`` with the rotor still (no whirl).
    Fields: ``predictions.updating.ModePoint``.
    """

    def to_json(self) -> dict:
        return {"frequency_hz": self.frequency_hz, "damping_ratio": self.damping_ratio,
                "real_part_1_s": self.real_part_1_s, "phase_deg": _num(self.phase_deg)}


def pylon_modes(ss, rotor_still: bool) -> list[PredictedPoint]:
    """The two pylon modes of a state-space model (``predictions.updating.zero_wind_modes``)."""
    from ..predictions.updating import zero_wind_modes

    return [PredictedPoint(m.name, m.frequency_hz, m.damping_ratio, m.real_part_1_s, m.phase_deg)
            for m in zero_wind_modes(ss, rotor_still)]


def predicted_modes_at(model, v_m_s: float, rpm: float) -> list[PredictedPoint]:
    """Predicted pylon modes at tunnel speed ``v_m_s`` [m/s] and rotor speed ``rpm``.

    With the rotor still (``rpm < 1``) only the structure counts (no aerodynamics of a
    propeller that does not turn, as in the digital twin); a model that cannot evaluate its
    aerodynamics at this point (e.g. the BEMT at zero wind) falls back to the structure too.
    """
    from ..predictions.model import rpm_to_rad_s

    still = rpm < ROTOR_STILL_RPM
    omega = rpm_to_rad_s(max(rpm, 0.0))
    if still:
        ss = model.state_space(float(v_m_s), omega, aero=False)
    else:
        try:
            ss = model.state_space(float(v_m_s), omega)
        except (ModelError, ValueError, ArithmeticError, np.linalg.LinAlgError):
            ss = model.state_space(float(v_m_s), omega, aero=False)
    return pylon_modes(ss, still)


def _num(x):
    if x is None:
        return None
    try:
        x = float(x)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


# ============================================================================ analysis

@dataclass(frozen=True)
class StepAnalysis:
    """One window: what was identified, what was predicted, and what the run itself found."""

    record: StepRecord
    identification: Any = None                   # IdentificationResult or None
    error: str = ""
    predicted: tuple = ()                        # PredictedPoint at the measured V and rpm
    selected: dict = field(default_factory=dict)  # "backward"/"forward" -> Mode used for the extrapolation
    comparison: Any = None                       # analysis.compare.Comparison or None
    run: dict | None = None                      # the run's own assessment (JSON of procedures Assessment)
    assessment: Any = None                       # analysis.step.StepAssessment (checks against the prediction)

    @property
    def modes(self) -> tuple:
        return () if self.identification is None else tuple(self.identification.modes)

    def predicted_mode(self, name: str) -> PredictedPoint | None:
        return next((p for p in self.predicted if p.name == name), None)

    def to_json(self) -> dict:
        r = self.record
        ident = self.identification
        return {
            "step": r.step_index, "step_number": r.step_index + 1, "request_id": r.request_id, "source": r.source, "held": r.held,
            "v_set_m_s": _num(r.v_set_m_s), "v_m_s": _num(r.v_m_s), "rpm": _num(r.rpm),
            "air_density_kg_m3": _num(r.air_density_kg_m3), "t0_s": r.t0_s, "t1_s": r.t1_s,
            "method": None if ident is None else ident.method,
            "excitation": None if ident is None else ident.excitation,
            "modes": [m.to_dict() for m in self.modes],
            "warnings": [] if ident is None else list(ident.warnings),
            "oscillations": [] if ident is None else [o.to_dict() for o in ident.oscillations],
            "selected": {k: (None if m is None else {"frequency_hz": float(m.frequency_hz),
                                                     "damping_ratio": float(m.damping_ratio)})
                         for k, m in self.selected.items()},
            "predicted": {p.name if p.name != "unknown" else f"mode_{i + 1}": p.to_json()
                          for i, p in enumerate(self.predicted)},
            "comparison": None if self.comparison is None else self.comparison.to_dict(),
            "run": self.run,
            "error": self.error,
        }


@dataclass
class RecordingAnalysis:
    """Everything ``whirl analyze`` found in one recording."""

    path: str
    data: Recording                           # the recording analysed
    steps: list
    rig: Any = None
    rig_source: str = ""
    model_name: str = ""
    prediction_source: str = ""                 # "updated" (the ground test's rig.updated.yaml), "prior", "--rig"
    prediction: Any = None                      # predictions.predict.Prediction over V at prediction_rpm
    prediction_rpm: float | None = None
    extrapolation: Any = None                   # analysis.extrapolate.FlutterExtrapolation
    extrapolation_steps: list = field(default_factory=list)   # the StepAnalysis used
    band_hz: tuple = ()
    method: str = "auto"
    notes: list = field(default_factory=list)
    outcome: dict = field(default_factory=dict)

    @property
    def predicted_v_crit_m_s(self) -> float | None:
        return None if self.prediction is None else self.prediction.v_crit_m_s

    @property
    def run_v_crit(self) -> tuple[float | None, tuple | None]:
        """The run's own last extrapolated V_crit and interval (from its assessments)."""
        for a in reversed(self.data.reader.assessments()):
            if a.get("v_crit_extrapolated_m_s") is not None:
                iv = a.get("v_crit_interval_m_s")
                return float(a["v_crit_extrapolated_m_s"]), (None if iv is None else tuple(iv))
        return None, None

    def to_json(self) -> dict:
        ex = self.extrapolation
        run_vc, run_iv = self.run_v_crit

        def fit(t):
            if t is None:
                return None
            return {"v_crit_m_s": _num(t.v_crit_m_s), "interval_m_s": [_num(x) for x in t.interval_m_s],
                    "coefficients": [float(c) for c in t.coefficients], "variable": t.variable, "note": t.note}

        rep = self.data.reader.report
        return {
            "recording": self.path,
            "complete": rep.complete,
            "recovery": {"messages": rep.messages, "truncated_bytes": rep.truncated_bytes,
                         "bad_chunks": rep.bad_chunks, "problems": list(rep.problems)},
            "rig": None if self.rig is None else self.rig.name, "rig_source": self.rig_source,
            "model": self.model_name, "method": self.method, "band_hz": list(self.band_hz),
            "outcome": self.outcome or None,
            "steps": [s.to_json() for s in self.steps],
            "v_crit": {
                "extrapolated_m_s": None if ex is None else _num(ex.v_crit_m_s),
                "interval_m_s": None if ex is None else [_num(x) for x in ex.interval_m_s],
                "method": None if ex is None else ex.method,
                "confidence": None if ex is None else ex.confidence,
                "message": None if ex is None else ex.message,
                "decay_rate": None if ex is None else fit(ex.decay_rate),
                "zimmerman_weissenburger": None if ex is None else fit(ex.flutter_margin),
                "steps_used": [s.record.request_id for s in self.extrapolation_steps],
                "predicted_m_s": _num(self.predicted_v_crit_m_s),
                "predicted_mode": None if self.prediction is None else self.prediction.critical_mode,
                "prediction_rpm": _num(self.prediction_rpm),
                "prediction_source": self.prediction_source or None,
                "run_extrapolated_m_s": _num(run_vc),
                "run_interval_m_s": None if run_iv is None else [_num(x) for x in run_iv],
                "run_predicted_prior_m_s": _summary_v(self.data.prediction),
                "run_predicted_updated_m_s": _summary_v(self.data.updated_prediction),
                "run_predicted_updated_interval_m_s": _summary_interval(self.data.updated_prediction),
            },
            "notes": list(self.notes),
        }


def _summary_v(p) -> float | None:
    return None if p is None else _num(p.v_crit_m_s)


def _summary_interval(p) -> list | None:
    return None if p is None or p.v_crit_interval_m_s is None else [_num(x) for x in p.v_crit_interval_m_s]


def identify_step(rec: StepRecord, *, method: str = "auto", band_hz: tuple | None = None,
                  rotation: str = "ccw_from_front"):
    """Identify the modes of one ground-test window (the calibration's; a tunnel step goes through
    :func:`assess_window`): ``(IdentificationResult, "")`` or ``(None, why not)``.

    The window's channels are the accelerometers' pitch and yaw angular accelerations; the mean
    measured rotor speed has its orders removed.
    """
    from ..analysis.identify import identify
    from ..procedures.assess import ACCEL_KINDS

    kw = {"method": method, "rotation": rotation, "channel_kinds": ACCEL_KINDS}
    if rec.rpm >= ROTOR_STILL_RPM:
        kw["rpm"] = float(rec.rpm)
    if band_hz is not None:
        kw["band_hz"] = tuple(band_hz)
    try:
        return identify(rec.t_s, {"pitch": rec.pitch, "yaw": rec.yaw}, **kw), ""
    except (ValueError, RigError, np.linalg.LinAlgError, FloatingPointError, ArithmeticError) as err:
        return None, f"identification failed: {err}"


def _select(step, rpm: float) -> dict:
    """The backward and forward estimate of a window: the step assessment's (the mode of each whirl
    tag nearest the prediction, ``IdentificationResult.pick``). Without tags (rotor still, or a
    classification that failed) the lowest mode is called ``backward`` and the next ``forward``,
    as :meth:`StepModes.from_modes` does."""
    out = {"backward": None, "forward": None}
    if step is None or step.identification is None or not step.identification.modes:
        return out
    out = {w: step.check(w).measured for w in out}
    if out["backward"] is None and out["forward"] is None and rpm >= ROTOR_STILL_RPM:
        from ..analysis.extrapolate import StepModes

        sm = StepModes.from_modes(0.0, rpm, step.identification.modes)
        out = {"backward": sm.backward, "forward": sm.forward}
    return out


def _critical_curve(model, steps, rpm: float, step_m_s: float = 0.1):
    """The predicted backward mode over speed, from the slowest step to well past the fastest
    (the model-informed extrapolation's curve), or None without a model."""
    if model is None or not steps:
        return None
    from ..predictions.model import rpm_to_rad_s
    from ..predictions.predict import predict

    v = [s.record.v_m_s for s in steps]
    grid = np.arange(max(0.0, min(v) - 1.0), 1.6 * max(v) + step_m_s, step_m_s)
    try:
        pred = predict(model, grid, rpm_to_rad_s(rpm), rpm=rpm)
    except (ModelError, ValueError, ArithmeticError, np.linalg.LinAlgError):
        return None
    return next((m for m in pred.modes if m.name == "backward"), None)


def band_from_predictions(points: Sequence, lo_factor: float = 0.6, hi_factor: float = 1.5,
                          floor_hz: float = 0.3) -> tuple | None:
    """An identification band [Hz] around the predicted pylon modes: ``[0.6 f_min, 1.5 f_max]``.

    Wide enough for a model that is off by ~30 % in stiffness (15 % in frequency), narrow enough
    to keep the rotor lines (1P = rpm / 60, 33 Hz at 2000 rpm) and low-frequency drift out. None
    without predicted modes.
    """
    f = [float(p.frequency_hz) for p in points if p.frequency_hz and math.isfinite(p.frequency_hz)]
    if not f:
        return None
    return (round(max(floor_hz, lo_factor * min(f)), 2), round(hi_factor * max(f), 2))


def _plan_settings(plan: dict | None) -> tuple[str | None, tuple | None]:
    if not plan:
        return None, None
    acq = plan.get("acquisition") or {}
    band = acq.get("band_hz")
    return acq.get("method"), (tuple(float(x) for x in band) if band else None)


def _validated_plan(res: "RecordingAnalysis", recording: Recording):
    """The recording's plan, validated (its steps' excitation gives the sim taps' times), or None and a note."""
    if recording.plan_data is None:
        return None
    try:
        return recording.plan(res.rig)
    except ConfigError as err:
        res.notes.append(f"sim tap times not used (the identification finds the taps): {err}")
        return None


#: Which of a recording's models ``analyze`` predicts with (``model_source``).
MODEL_SOURCES = ("auto", "updated", "prior")


def _recorded_rig(res: "RecordingAnalysis", recording: Recording, overrides, model_source: str):
    """The recording's rig to predict with: the one the campaign's ground test updated
    (``rig.updated.yaml``) when there is one and ``model_source`` is ``auto`` or ``updated``, else the
    prior (``rig.yaml``). ``updated`` without an update raises :class:`ConfigError`; under ``auto`` an
    update that does not validate falls back to the prior with a note."""
    if model_source == "updated" or (model_source == "auto" and recording.has_updated_rig):
        try:
            rig = recording.rig(overrides, updated=True)
            res.rig_source = f"recording ({recording.rig_data(updated=True)[1]})"
            res.prediction_source = "updated"
            return rig
        except ConfigError as err:
            if model_source == "updated":
                raise
            res.notes.append(f"the ground test's updated rig is not used (the prior is): {err}")
    rig = recording.rig(overrides)
    res.rig_source = f"recording ({recording.rig_data()[1]})"
    res.prediction_source = "prior"
    return rig


def _rig_and_model(res: "RecordingAnalysis", recording: Recording, rig, overrides, flexible, model_source="auto"):
    """The rig (given, else the recording's, :func:`_recorded_rig`) and its whirl model; None and a note
    when there is none."""
    if rig is None:
        try:
            rig = _recorded_rig(res, recording, overrides, model_source)
        except ConfigError as err:
            if model_source == "updated":
                raise
            res.notes.append(f"no prediction: {err}")
            return None, None
    else:
        res.rig_source = str(rig.get("_source", "--rig"))
        res.prediction_source = "--rig"
    from ..predictions.model import build_model

    try:
        model = build_model(rig, flexible=flexible)
    except (ModelError, ValueError, ArithmeticError, ImportError) as err:
        res.notes.append(f"no prediction: the model cannot be built: {err}")
        return rig, None
    res.model_name = model.name
    return rig, model


def _predicted_per_step(res: "RecordingAnalysis", records, model) -> list[list]:
    """The pylon modes predicted at each window's measured speed and rpm."""
    out = []
    for rec in records:
        predicted: list = []
        if model is not None:
            try:
                predicted = predicted_modes_at(model, rec.v_m_s, rec.rpm)
            except (ModelError, ValueError, ArithmeticError, np.linalg.LinAlgError) as e:
                res.notes.append(f"step {rec.step_index + 1}: no prediction at {rec.v_m_s:.2f} m/s, "
                                 f"{rec.rpm:.0f} rpm: {e}")
        out.append(predicted)
    return out


def _point_curves(predicted: Sequence[PredictedPoint], v_m_s: float) -> dict:
    """The whirl modes predicted at a window's measured speed and rpm, as the curves
    :func:`~whirlrig.analysis.step.assess_step` reads: constant over a +-1 m/s span, so that they
    give back exactly the predicted point at ``v_m_s`` (each window has its own rotor speed - the
    steps of a ground test differ - so one curve over speed at one rpm would not do)."""
    from ..analysis.model_informed import ModelCurve

    v = np.array([v_m_s - 1.0, v_m_s, v_m_s + 1.0])
    return {p.name: ModelCurve(v, np.full(3, p.frequency_hz), np.full(3, p.damping_ratio))
            for p in predicted if p.name in ("backward", "forward")}


def _tap_times(plan, rec: StepRecord) -> list[float] | None:
    """The sim taps of a window of the procedure (``/procedure/windows``), from the recording's plan."""
    from ..procedures.assess import sim_tap_times

    return sim_tap_times(plan, rec.step_index, rec.t0_s) if plan is not None and rec.source == "window" else None


def assess_window(rec: StepRecord, predicted: Sequence[PredictedPoint] = (), *, plan=None, method: str = "auto",
                  band_hz: tuple | None = None, rotation: str = "ccw_from_front"):
    """One recorded window through the live run's step assessment
    (:func:`whirlrig.analysis.step.assess_step`, as :class:`whirlrig.procedures.assess.Assessor`
    calls it): ``(StepAssessment, "")``, or ``(None, why not)``."""
    from ..analysis.step import assess_step
    from ..procedures.assess import ACCEL_KINDS

    try:
        step = assess_step(rec.t_s, {"pitch": rec.pitch, "yaw": rec.yaw}, speed_m_s=rec.v_m_s, rpm=rec.rpm,
                           prediction=_point_curves(predicted, rec.v_m_s), taps_s=_tap_times(plan, rec),
                           channel_kinds=ACCEL_KINDS, method=method, band_hz=band_hz, rotation=rotation)
    except (ValueError, RigError, np.linalg.LinAlgError, ArithmeticError) as err:
        return None, f"identification failed: {err}"
    return step, step.error


def _identify_steps(res: "RecordingAnalysis", records, predicted_of, assessments: dict, rotation: str,
                    plan) -> None:
    """Assess every window and compare it with its prediction (``res.steps``)."""
    from ..analysis.compare import compare_with_prediction
    from .progress import tracked

    for rec, predicted in tracked(list(zip(records, predicted_of)), "whirl analyze: identifying steps"):
        step, err = assess_window(rec, predicted, plan=plan, method=res.method, band_hz=res.band_hz or None,
                                  rotation=rotation)
        ident = None if step is None else step.identification
        modes = () if ident is None else ident.modes
        comp = None
        if modes and predicted:
            try:
                comp = compare_with_prediction(modes, predicted)
            except ValueError as e:
                res.notes.append(f"step {rec.step_index + 1}: comparison failed: {e}")
        res.steps.append(StepAnalysis(rec, ident, err, tuple(predicted), _select(step, rec.rpm), comp,
                                      assessments.get(rec.request_id), step))


def _extrapolate(res: "RecordingAnalysis", n_bootstrap: int, model) -> float | None:
    """V_crit from the last window of each step in the tunnel, at the run's main rotor speed (returned)."""
    from ..analysis.extrapolate import StepModes, extrapolate_flutter

    wind = [s for s in res.steps if s.record.v_m_s >= TUNNEL_OFF_M_S and not s.record.held
            and s.selected.get("backward") is not None]
    rpm_main = float(np.median([s.record.rpm for s in wind])) if wind else None
    if rpm_main is not None:
        keep = [s for s in wind if abs(s.record.rpm - rpm_main) <= max(0.02 * rpm_main, 20.0)]
        if len(keep) < len(wind):
            res.notes.append(f"extrapolation at {rpm_main:.0f} rpm only: {len(wind) - len(keep)} step(s) at "
                             f"another rotor speed left out")
        wind = keep
    res.extrapolation_steps = wind
    if len({round(s.record.v_m_s, 1) for s in wind}) < 2:
        res.notes.append("no extrapolation: fewer than two tunnel speeds with an identified backward mode")
        return rpm_main
    rho = [s.record.air_density_kg_m3 for s in wind if s.record.air_density_kg_m3]
    sm = [StepModes(s.record.v_m_s, s.record.rpm, s.selected.get("backward"), s.selected.get("forward"),
                    s.record.air_density_kg_m3 or None) for s in wind]
    kw = {"n_bootstrap": n_bootstrap}
    if rho:
        kw["air_density_kg_m3"] = float(np.mean(rho))
    curve = _critical_curve(model, wind, rpm_main)
    if curve is not None:        # model-informed extrapolation on the prediction's own curve
        kw["prediction"] = curve
    try:
        res.extrapolation = extrapolate_flutter(sm, **kw)
    except ValueError as e:
        res.notes.append(f"no extrapolation: {e}")
    return rpm_main


def _predict_curves(res: "RecordingAnalysis", model, rig, rpm: float, v_step_m_s: float) -> None:
    """The predicted modes over the run's speeds (and past the extrapolated V_crit) at ``rpm``."""
    from ..predictions.model import rpm_to_rad_s
    from ..predictions.predict import predict

    vs = [s.record.v_m_s for s in res.steps if s.record.v_m_s >= TUNNEL_OFF_M_S]
    op = rig.operating
    lo = min([float(op.free_stream_min_m_s)] + vs)
    hi = max([float(op.free_stream_max_m_s)] + [v + 1.0 for v in vs])
    ex = res.extrapolation
    if ex is not None and ex.v_crit_m_s is not None and math.isfinite(ex.v_crit_m_s):
        hi = max(hi, min(ex.v_crit_m_s + 1.0, 2.0 * hi))
    lo = max(0.0, math.floor(lo / v_step_m_s) * v_step_m_s - v_step_m_s)
    grid = np.arange(lo, hi + 0.5 * v_step_m_s, v_step_m_s)
    try:
        res.prediction = predict(model, grid, rpm_to_rad_s(rpm), rpm=rpm)
        res.prediction_rpm = rpm
    except (ModelError, ValueError, ArithmeticError, np.linalg.LinAlgError) as e:
        res.notes.append(f"no predicted curves at {rpm:.0f} rpm: {e}")


def analyze(recording: Recording | str | Path, *, rig=None, overrides: Sequence[str] = (), method: str | None = None,
            band_hz: tuple | None = None, flexible: bool | None = None, predict_curves: bool = True,
            v_step_m_s: float = 0.25, n_bootstrap: int = 1000, with_prediction: bool = True,
            min_window_s: float = MIN_WINDOW_S, model_source: str = "auto") -> "RecordingAnalysis":
    """Analyse a tunnel-run recording, step by step (module docstring).

    Parameters
    ----------
    recording : :class:`~whirlrig.rig.recorded.Recording`, or the path of one (MCAP, finished or unfinished)
    rig : validated rig, optional
        Overrides the rig description stored in the recording.
    overrides : ``KEY=VALUE`` strings applied to the recording's rig (ignored with ``rig``).
    method, band_hz : identification method and band [Hz] (default: the plan's, else ``auto``
        and the identification's default band).
    flexible : blade model of the prediction (None: the rig's choice; False: rigid blades).
    predict_curves : also predict the modes over a speed range at the run's rotor speed.
    v_step_m_s : speed step of that range [m/s].
    with_prediction : False skips every prediction (no rig needed).
    min_window_s : shortest window analysed [s].
    model_source : {"auto", "updated", "prior"}
        Which of the recording's rigs predicts (ignored with ``rig``): ``auto`` the one the campaign's
        ground test updated (``rig.updated.yaml``) when the recording holds one, else the prior
        (``rig.yaml``); ``updated`` insists on the update (:class:`ConfigError` without one). The
        run's prior and updated V_crit are reported either way (``to_json()["v_crit"]``).

    Returns
    -------
    RecordingAnalysis
    """
    rec = recording if isinstance(recording, Recording) else Recording.open(recording)
    rec.load()
    res = RecordingAnalysis(rec.path, rec, [], notes=list(rec.notes))
    res.outcome = rec.outcome
    plan_method, plan_band = _plan_settings(rec.plan_data)
    res.method = method or plan_method or "auto"
    res.band_hz = tuple(band_hz) if band_hz is not None else (plan_band or ())
    if model_source not in MODEL_SOURCES:
        raise ConfigError("analyze", "model_source", f"one of {', '.join(MODEL_SOURCES)}", model_source)
    model = None
    if with_prediction:
        rig, model = _rig_and_model(res, rec, rig, overrides, flexible, model_source)
    res.rig = rig
    records = rec.steps(min_window_s)
    res.notes += rec.step_notes(min_window_s)
    predicted_of = _predicted_per_step(res, records, model)
    if not res.band_hz:
        auto = band_from_predictions([p for ps in predicted_of for p in ps])
        if auto is not None:
            res.band_hz = auto
            res.notes.append(f"identification band {auto[0]:.2f}-{auto[1]:.2f} Hz from the predicted pylon "
                             f"modes (no band in the recording's plan; --band to choose)")
    rotation = "ccw_from_front" if res.rig is None else str(res.rig.operating.rotation)
    _identify_steps(res, records, predicted_of, {int(a.get("request_id", -1)): a for a in rec.assessments()},
                    rotation, _validated_plan(res, rec))
    rpm_main = _extrapolate(res, n_bootstrap, model)
    if model is not None and predict_curves:
        rpm = rpm_main if rpm_main is not None else float(res.rig.operating.rotor_speed_rpm)
        _predict_curves(res, model, res.rig, rpm, v_step_m_s)
    return res


def clean_json(o):
    """``o`` with numpy scalars and arrays made plain and non-finite floats made ``None`` (strict JSON)."""
    if isinstance(o, dict):
        return {str(k): clean_json(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [clean_json(v) for v in o]
    if isinstance(o, np.ndarray):
        return [clean_json(v) for v in o.tolist()]
    if isinstance(o, np.generic):
        o = o.item()
    if isinstance(o, float):
        return o if math.isfinite(o) else None
    if o is None or isinstance(o, (str, int, bool)):
        return o
    return str(o)
