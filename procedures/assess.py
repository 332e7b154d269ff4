"""ASSESS and PREFLIGHT computations: identification of a step's window and the prediction.

These are the runner's handlers of :class:`~whirlrig.procedures.commands.RequestAssessment`
and :class:`~whirlrig.procedures.commands.ComputePrediction`. They only glue
the pure cores together: the window comes from the acquisition bus's
:class:`~whirlrig.base.bus.WindowBuffer`, the step assessment (identification, comparison with
the prediction, flutter-speed extrapolation) is :func:`whirlrig.analysis.step.assess_step`, the
same function ``whirl analyze`` calls on a recorded window, the prediction comes from
:mod:`whirlrig.predictions`. Any failure becomes an ``Assessment`` with an
``error`` text (the machine then holds or goes on; the acceleration limit still
guards the rig), never an exception in the safety loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..analysis.extrapolate import StepModes
from ..analysis.step import assess_identified, assess_step
from ..base.clock import NS_PER_S
from ..base.errors import RigError
from .commands import (Assessment, ComputePrediction, ModeEstimate, PredictedMode, PredictionSummary,
                       RequestAssessment)

__all__ = ["StepData", "Assessor", "ACCEL_KINDS", "sim_tap_times", "prediction_curves", "predict_summary",
           "prediction_from_result", "window_data"]


@dataclass(frozen=True)
class StepData:
    """The samples of one step's window, as the identification wants them."""

    t_s: np.ndarray
    pitch: np.ndarray
    yaw: np.ndarray
    v_m_s: float | None            # mean measured tunnel speed
    rpm: float | None              # mean rotor speed


def _find_accel(buffer) -> tuple[str, int, int] | None:
    for ch in buffer.channels_held():
        names = buffer.names(ch)
        ip = next((i for i, n in enumerate(names) if n.startswith("pitch")), None)
        iy = next((i for i, n in enumerate(names) if n.startswith("yaw")), None)
        if ip is not None and iy is not None:
            return ch, ip, iy
    return None


def _mean_of(buffer, channels, col: int, t0: int, t1: int) -> float | None:
    for ch in channels:
        t, v = buffer.window(ch, t0, t1)
        if t.size and v.shape[1] > col:
            x = v[:, col]
            x = x[np.isfinite(x)]
            if x.size:
                return float(np.mean(x))
    return None


def window_data(buffer, t0_ns: int, t1_ns: int) -> StepData:
    """Pitch/yaw accelerations and mean V and rpm of the window ``[t0, t1)`` from a WindowBuffer."""
    found = _find_accel(buffer)
    if found is None:
        raise RigError("no accelerometer channel with pitch and yaw values in the acquisition buffer")
    ch, ip, iy = found
    t, v = buffer.window(ch, t0_ns, t1_ns)
    return StepData(t_s=t / NS_PER_S, pitch=v[:, ip], yaw=v[:, iy],
                    v_m_s=_mean_of(buffer, ("tunnel", "tunnel.speed"), 0, t0_ns, t1_ns),
                    rpm=_mean_of(buffer, ("tach.rpm",), 0, t0_ns, t1_ns))


#: the channel kinds of the accelerometers' pitch and yaw (their feed-through, for the identification)
ACCEL_KINDS = {"pitch": "acceleration", "yaw": "acceleration"}


def sim_tap_times(plan, step_index: int, t0_s: float) -> list[float] | None:
    """When the twin's exciter tapped in step ``step_index`` [s]: at the window start ``t0_s``, then
    every ``interval_s``; None for operator taps and ambient steps (their time is not known: the
    identification finds them). The live run and the offline analysis both take the times from here."""
    steps = getattr(plan, "steps", ())
    if not (0 <= step_index < len(steps)):
        return None
    exc = getattr(steps[step_index], "excitation", None)
    if exc is None or getattr(exc, "kind", None) != "sim_tap":
        return None
    return [t0_s + k * float(exc.interval_s) for k in range(int(exc.taps))]


def prediction_curves(prediction: PredictionSummary | None) -> dict:
    """``{"backward": PredictedMode, "forward": PredictedMode}`` (the curves :func:`assess_step` reads)."""
    if prediction is None:
        return {}
    return {m.name: m for m in prediction.modes if m.name in ("backward", "forward")}


def _estimate(check) -> ModeEstimate | None:
    m = check.measured
    if m is None:
        return None

    def num(x):
        return None if x is None or not math.isfinite(float(x)) else float(x)

    return ModeEstimate(check.whirl, float(m.frequency_hz), float(m.damping_ratio), num(m.frequency_std_hz),
                        num(m.damping_ratio_std), num(check.predicted_frequency_hz), num(check.predicted_damping_ratio),
                        bool(check.mismatch), num(check.predicted_frequency_std_hz), num(check.predicted_damping_std))


def _untagged(result, tagged: tuple) -> tuple:
    """A ground test's modes without a whirl tag (rotor still: pitch and yaw modes, no gyroscopic split),
    which the whirl-mode checks leave out; the model update pairs them with the beam model's modes."""
    out = []
    seen = {(round(m.frequency_hz, 9), m.name) for m in tagged}
    for m in getattr(result, "modes", ()) or ():
        name = str(getattr(m, "whirl", "unknown") or "unknown")
        if name in ("backward", "forward") or (round(float(m.frequency_hz), 9), name) in seen:
            continue
        fs, zs = getattr(m, "frequency_std_hz", None), getattr(m, "damping_ratio_std", None)
        out.append(ModeEstimate(name, float(m.frequency_hz), float(m.damping_ratio),
                                None if fs is None or not math.isfinite(fs) else float(fs),
                                None if zs is None or not math.isfinite(zs) else float(zs)))
    return tuple(out)


def _v_crit(ex) -> tuple:
    """(V_crit, interval) of a FlutterExtrapolation; an unbounded or undetermined end is None. With no
    crossing in range the interval's finite lower end is kept, ``(None, (lower, None))``: how far the
    steps exclude flutter (``Assessment.v_crit_above_m_s``)."""
    if ex is None:
        return None, None
    iv = None if ex.interval_m_s is None else tuple(
        float(x) if x is not None and math.isfinite(float(x)) else None for x in ex.interval_m_s)
    if ex.v_crit_m_s is None or not math.isfinite(float(ex.v_crit_m_s)):
        return None, ((iv[0], None) if iv and iv[0] is not None else None)
    return float(ex.v_crit_m_s), iv


class Assessor:
    """The runner's ASSESS handler: one step's window through :func:`whirlrig.analysis.step.assess_step`.

    It takes the window's pitch and yaw accelerations and mean tunnel and rotor speeds from the
    :class:`~whirlrig.base.bus.WindowBuffer`, calls ``assess_step`` with the plan's method and band,
    the rig's rotation sense, the sim taps' times and the run's prediction, then extrapolates V_crit
    from every step so far (:func:`~whirlrig.analysis.step.assess_identified` on the identified
    window: a failed extrapolation keeps the step's modes), and returns the procedure's
    :class:`~whirlrig.procedures.commands.Assessment`. ``whirl analyze`` calls the same function on
    the recorded windows (:mod:`whirlrig.rig.offline`).

    Parameters
    ----------
    plan : Plan (its ``method``, ``band_hz``, ``steps``)
    rotation : str
        The rig's rotation sense (``operating.rotation``), for the whirl-direction tag.
    air_density_kg_m3 : float, optional
        For the dynamic pressure of the flutter-margin fit (the rig's ``air.density_kg_m3``).
    """

    def __init__(self, plan, rotation: str = "ccw_from_front", air_density_kg_m3: float | None = None):
        self.plan = plan
        self.rotation = rotation
        self.air_density_kg_m3 = air_density_kg_m3
        self.history: list[Assessment] = []     # every window's Assessment: the V_crit extrapolation's steps

    def __call__(self, req: RequestAssessment, buffer, prediction: PredictionSummary | None) -> Assessment:
        base = dict(request_id=req.request_id, step_index=req.step_index, t0_ns=req.t0_ns, t1_ns=req.t1_ns)
        try:
            data = window_data(buffer, req.t0_ns, req.t1_ns)
        except RigError as err:
            return self._keep(Assessment(v_m_s=req.v_set_m_s, rpm=None, error=str(err), **base))
        v = data.v_m_s if data.v_m_s is not None else req.v_set_m_s
        if data.t_s.size < 16:
            return self._keep(Assessment(v_m_s=v, rpm=data.rpm, error=f"only {data.t_s.size} samples in the window",
                                         **base))
        rpm = data.rpm
        if rpm is None and req.phase == "ground" and req.rpm_set == 0:
            rpm = 0.0          # a ground-test step with the rotor held still: no pulses is what "still" looks like
        if rpm is None:
            return self._keep(Assessment(v_m_s=v, rpm=None, error="no rotor speed measured in the window (tachometer)",
                                         **base))
        base["phase"] = req.phase
        curves = prediction_curves(prediction)
        try:
            step = assess_step(data.t_s, {"pitch": data.pitch, "yaw": data.yaw}, speed_m_s=v, rpm=rpm,
                               prediction=curves, taps_s=self._tap_times(req), channel_kinds=ACCEL_KINDS,
                               method=self.plan.method, band_hz=req.band_hz or self.plan.band_hz,
                               rotation=self.rotation)
        except (RigError, ValueError, np.linalg.LinAlgError, FloatingPointError) as err:
            return self._keep(Assessment(v_m_s=v, rpm=rpm, error=f"assessment failed: {err}", **base))
        modes = tuple(e for e in (_estimate(c) for c in step.checks) if e is not None)
        if req.phase == "ground" and step.identification is not None:
            modes += _untagged(step.identification, modes)
        note = step.error
        vc = interval = None
        if step.identification is not None and req.phase != "ground":     # tunnel off: no flutter speed to extrapolate
            kw = {} if self.air_density_kg_m3 is None else {"air_density_kg_m3": float(self.air_density_kg_m3)}
            try:
                step = assess_identified(step.identification, speed_m_s=v, rpm=rpm, previous=self._previous(),
                                         prediction=curves, **kw)
                vc, interval = _v_crit(step.extrapolation)
            except (ValueError, np.linalg.LinAlgError, FloatingPointError) as err:
                note = f"extrapolation failed: {err}"
        ident = step.identification
        warned = () if ident is None else tuple(ident.warnings)
        osc = () if ident is None else tuple(o.to_dict() for o in ident.oscillations)
        return self._keep(Assessment(v_m_s=v, rpm=rpm, modes=modes, v_crit_extrapolated_m_s=vc,
                                     v_crit_interval_m_s=interval, error=note, warnings=warned, oscillations=osc,
                                     **base))

    def _tap_times(self, req: RequestAssessment) -> list[float] | None:
        """The taps' times [s]: the runner's own record of the exciter (``req.tap_times_ns``: an extended
        window holds more taps than its step's plan), else the plan's schedule (:func:`sim_tap_times`)."""
        if req.tap_times_ns:
            return [t / NS_PER_S for t in req.tap_times_ns]
        return sim_tap_times(self.plan, req.step_index, req.t0_ns / NS_PER_S)

    def _previous(self) -> list:
        """The earlier windows of :attr:`history` with a backward mode, for the extrapolation
        (``StepModes``). The runner may edit ``history`` (a ground-test copy of the assessor starts
        empty; an extended window replaces its step's earlier one)."""
        return [StepModes(a.v_m_s, a.rpm, a.mode("backward"), a.mode("forward")) for a in self.history
                if a.mode("backward") is not None and a.rpm is not None]

    def _keep(self, a: Assessment) -> Assessment:
        self.history.append(a)
        return a


def prediction_from_result(pred: Any, rpm: float) -> PredictionSummary:
    """A :class:`PredictionSummary` from ``whirlrig.predictions.predict.Prediction``."""
    modes = []
    for m in getattr(pred, "modes", ()):
        modes.append(PredictedMode(str(m.name), np.asarray(m.v_m_s, dtype=float),
                                   np.asarray(m.frequency_hz, dtype=float), np.asarray(m.damping_ratio, dtype=float)))
    vc = getattr(pred, "v_crit_m_s", None)
    return PredictionSummary(rpm=float(rpm), v_crit_m_s=None if vc is None else float(vc),
                             critical_mode=getattr(pred, "critical_mode", None), modes=tuple(modes),
                             model=str(getattr(pred, "model", "")))


def predict_summary(rig, cmd: ComputePrediction, step_m_s: float = 0.25) -> PredictionSummary:
    """Predict the whirl modes of ``rig`` over ``cmd.v_m_s`` = (low, high) at ``cmd.rpm``."""
    from ..predictions.model import build_model, rpm_to_rad_s
    from ..predictions.predict import predict

    lo, hi = float(cmd.v_m_s[0]), float(cmd.v_m_s[-1])
    grid = np.arange(lo, hi + 0.5 * step_m_s, step_m_s)
    model = build_model(rig)
    pred = predict(model, grid, rpm_to_rad_s(cmd.rpm), rpm=cmd.rpm)
    return prediction_from_result(pred, cmd.rpm)
