"""ASSESS and PREFLIGHT computations: identification of a step's window and the prediction.

These are the runner's handlers of :class:`~whirlrig.procedures.commands.RequestAssessment`
and :class:`~whirlrig.procedures.commands.ComputePrediction`. They only glue
the pure cores together: the window comes from the acquisition bus's
:class:`~whirlrig.base.bus.WindowBuffer`, the identification and the
flutter-speed extrapolation from :mod:`whirlrig.analysis`, the prediction from
:mod:`whirlrig.predictions`. Any failure becomes an ``Assessment`` with an
``error`` text (the machine then holds or goes on; the acceleration limit still
guards the rig), never an exception in the safety loop.
"""

from __future__ import annotations

import inspect
import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from ..base.clock import NS_PER_S
from ..base.errors import RigError
from .commands import (Assessment, ComputePrediction, ModeEstimate, PredictedMode, PredictionSummary,
                       RequestAssessment)

__all__ = ["StepData", "Assessor", "predict_summary", "prediction_from_result", "window_data"]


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


def _call_with_supported(fn: Callable, *args, **kwargs):
    """Call ``fn`` with only the keyword arguments its signature accepts."""
    try:
        params = inspect.signature(fn).parameters
    except (TypeError, ValueError):
        return fn(*args, **kwargs)
    kwargs = {k: v for k, v in kwargs.items() if v is not None}      # None: the callee's default
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
        return fn(*args, **kwargs)
    return fn(*args, **{k: v for k, v in kwargs.items() if k in params})


def _get(obj, *names, default=None):
    for n in names:
        if isinstance(obj, dict) and n in obj:
            return obj[n]
        if hasattr(obj, n):
            return getattr(obj, n)
    return default


class Assessor:
    """Identify the modes of a step's window, compare with the prediction, extrapolate V_crit.

    Parameters
    ----------
    plan : Plan
    rotation : str
        The rig's rotation sense (``operating.rotation``), for the whirl-direction tag.
    identify : callable, optional
        ``identify(t_s, signals, method=..., band_hz=..., rotation=...)``; default
        :func:`whirlrig.analysis.identify`.
    extrapolate : callable, optional
        ``extrapolate(assessments, air_density_kg_m3=...)``; default
        :func:`whirlrig.analysis.extrapolate.extrapolate_flutter` on ``StepModes`` built from
        the assessments that identified the backward mode.
    air_density_kg_m3 : float, optional
        For the dynamic pressure of the flutter-margin fit (the rig's ``air.density_kg_m3``).
    """

    def __init__(self, plan, rotation: str = "ccw_from_front", identify: Callable | None = None,
                 extrapolate: Callable | None = None, air_density_kg_m3: float | None = None):
        self.plan = plan
        self.rotation = rotation
        self.air_density_kg_m3 = air_density_kg_m3
        self._identify = identify
        self._extrapolate = extrapolate
        self.history: list[Assessment] = []

    @staticmethod
    def _analysis(name: str):
        """``whirlrig.analysis.<name>`` (a function of the package or of a module of that name)."""
        import importlib

        fn = None
        try:
            an = importlib.import_module("whirlrig.analysis")
            fn = getattr(an, name, None)
        except ImportError as err:  # pragma: no cover - the package always exists
            raise RigError(f"analysis unavailable: {err}") from err
        if not callable(fn):
            for modname in (name, "identify" if name == "identify" else "extrapolate", "flutter", "compare"):
                try:
                    mod = importlib.import_module(f"whirlrig.analysis.{modname}")
                except ImportError:
                    continue
                cand = getattr(mod, name, None)
                if callable(cand):
                    fn = cand
                    break
        if not callable(fn):
            raise RigError(f"analysis unavailable: whirlrig.analysis.{name} not found")
        return fn

    def __call__(self, req: RequestAssessment, buffer, prediction: PredictionSummary | None) -> Assessment:
        base = dict(request_id=req.request_id, step_index=req.step_index, t0_ns=req.t0_ns, t1_ns=req.t1_ns)
        try:
            data = window_data(buffer, req.t0_ns, req.t1_ns)
        except RigError as err:
            a = Assessment(v_m_s=req.v_set_m_s, rpm=None, error=str(err), **base)
            self.history.append(a)
            return a
        v = data.v_m_s if data.v_m_s is not None else req.v_set_m_s
        if data.t_s.size < 16:
            a = Assessment(v_m_s=v, rpm=data.rpm, error=f"only {data.t_s.size} samples in the window", **base)
            self.history.append(a)
            return a
        predicted = []
        for name in ("backward", "forward"):
            pm = None if prediction is None else prediction.mode(name)
            if pm is not None:
                pf, pz = pm.at(v)
                predicted.append(dict(frequency_hz=pf, damping_ratio=pz, whirl=name))
        try:
            identify = self._identify or self._analysis("identify")
            # the accelerometers' pitch and yaw (their feed-through), the measured rotor speed (its
            # orders are never modes), the sim taps' times, and the prediction (result.backward is
            # the mode nearest it)
            result = _call_with_supported(identify, data.t_s, {"pitch": data.pitch, "yaw": data.yaw},
                                          method=self.plan.method, band_hz=self.plan.band_hz, rotation=self.rotation,
                                          rpm=data.rpm, channel_kinds={"pitch": "acceleration", "yaw": "acceleration"},
                                          prediction=predicted or None, taps_s=self._tap_times(req))
        except (RigError, ValueError, np.linalg.LinAlgError, FloatingPointError) as err:
            a = Assessment(v_m_s=v, rpm=data.rpm, error=f"identification failed: {err}", **base)
            self.history.append(a)
            return a
        from ..analysis.compare import pick_mode

        free = _get(result, "excitation", default="free_decay") == "free_decay"
        raw = list(_get(result, "modes", default=()) or ())
        best: dict[str, ModeEstimate] = {}
        for name in ("backward", "forward", "unknown"):
            pf0 = None
            if prediction is not None and prediction.mode(name) is not None:
                pf0 = prediction.mode(name).at(v)[0]
            # one estimate per whirl direction, chosen as whirl analyze does: the mode nearest the
            # prediction (IdentificationResult.pick), else the strongest pole near it on a free
            # decay (spurious poles are weak), else the nearest
            picker = getattr(result, "pick", None)
            if callable(picker) and name != "unknown" and predicted:
                m = picker(name)
            else:
                m = pick_mode([x for x in raw if str(_get(x, "whirl", "name", default="unknown")) == name], pf0, free)
            if m is None:
                continue
            pf = pz = None
            if prediction is not None and prediction.mode(name) is not None:
                pf, pz = prediction.mode(name).at(v)
            fs = _get(m, "frequency_std_hz")
            zs = _get(m, "damping_ratio_std")
            best[name] = ModeEstimate(name, float(_get(m, "frequency_hz")), float(_get(m, "damping_ratio")),
                                      None if fs is None else float(fs), None if zs is None else float(zs), pf, pz)
        ordered = tuple(best[k] for k in ("backward", "forward", "unknown") if k in best)
        a = Assessment(v_m_s=v, rpm=data.rpm, modes=ordered, **base)
        vc, interval, note = self._extrapolate_with(a, prediction)
        a = Assessment(v_m_s=v, rpm=data.rpm, modes=ordered, v_crit_extrapolated_m_s=vc,
                       v_crit_interval_m_s=interval, error=note, **base)
        self.history.append(a)
        return a

    def _tap_times(self, req: RequestAssessment) -> list[float] | None:
        """When the twin's exciter tapped [s] (at the window start, then every ``interval_s``);
        None for operator taps (their time is not known: the identification finds them)."""
        steps = getattr(self.plan, "steps", ())
        if not (0 <= req.step_index < len(steps)):
            return None
        exc = getattr(steps[req.step_index], "excitation", None)
        if exc is None or getattr(exc, "kind", None) != "sim_tap":
            return None
        n = int(getattr(exc, "taps", 1) or 1)
        dt = float(getattr(exc, "interval_s", 0.0) or 0.0)
        return [req.t0_ns / NS_PER_S + k * dt for k in range(n)]

    def _extrapolate_with(self, current: Assessment, prediction) -> tuple:
        """V_crit extrapolated from every step so far that identified the backward mode."""
        steps = [h for h in self.history if h.mode("backward") is not None] + (
            [current] if current.mode("backward") is not None else [])
        if len(steps) < 2:
            return None, None, ""
        try:
            fn = self._extrapolate or self._analysis("extrapolate_flutter")
        except RigError:
            return None, None, ""
        try:
            if self._extrapolate is None:
                from ..analysis.extrapolate import StepModes

                args = [StepModes(a.v_m_s, a.rpm if a.rpm is not None else self.plan.rotor_speed_rpm,
                                  a.mode("backward"), a.mode("forward")) for a in steps]
            else:
                args = steps
            curve = None if prediction is None else prediction.mode("backward")   # model-informed
            res = _call_with_supported(fn, args, air_density_kg_m3=self.air_density_kg_m3, prediction=curve)
        except (RigError, ValueError, ImportError, np.linalg.LinAlgError, FloatingPointError) as err:
            return None, None, f"extrapolation failed: {err}"
        vc = _get(res, "v_crit_m_s")
        interval = _get(res, "interval_m_s")
        if vc is None or not math.isfinite(float(vc)):
            return None, None, ""
        if interval is not None:
            interval = tuple(float(x) for x in interval)
            if not all(math.isfinite(x) for x in interval):
                interval = tuple(x if math.isfinite(x) else None for x in interval)
        return float(vc), interval, ""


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
