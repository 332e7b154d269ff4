"""Assess one tunnel step: the whirl modes with their damping and std, the mismatch against the
prediction, and the extrapolated V_crit with its interval - one function for the live run and the
offline analysis alike.

:func:`assess_step` identifies the step's window (:func:`whirlrig.analysis.identify.identify`
with the measured rpm, the channels' kinds, the known tap times and the prediction at the
measured speed), takes the backward and forward whirl modes (the ones nearest the prediction),
compares each with the prediction and extrapolates the flutter speed from the previous steps and
this one with the prediction's curve of the critical mode
(:func:`whirlrig.analysis.extrapolate.extrapolate_flutter`, model-informed). A caller that has
already identified the window passes the result to :func:`assess_identified`.

Mismatch (:mod:`whirlrig.analysis.mismatch`): the measured frequency or damping differs from the
predicted by more than ``mismatch_sigma`` (3) std of the difference (the measurement's and, for an
updated model, the prediction's own) and by more than 0.5 % in frequency or 0.05 % in damping ratio -
the operator must see when the model is wrong.

The decisions (hold, extend the dwell, step, stop) are not made here: they belong to the
procedure, which gets every number it needs from :class:`StepAssessment`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from .extrapolate import FlutterExtrapolation, StepModes, extrapolate_flutter
from .identify import identify
from .mismatch import diff_sigma, is_mismatch
from .model_informed import curve_of
from .modes import IdentificationResult, Mode

__all__ = ["ModeCheck", "StepAssessment", "assess_step", "assess_identified", "predicted_at"]

WHIRLS = ("backward", "forward")


@dataclass(frozen=True)
class ModeCheck:
    """One whirl mode of the step against its prediction (measured None: not identified).

    ``frequency_diff_sigma`` and ``damping_diff_sigma`` are measured minus predicted over the std of
    the difference (the measurement's, and the prediction's own where it has one: ``predicted_*_std``);
    ``mismatch`` by :func:`whirlrig.analysis.mismatch.is_mismatch`.
    """

    whirl: str
    measured: Mode | None
    predicted_frequency_hz: float | None = None
    predicted_damping_ratio: float | None = None
    frequency_diff_sigma: float | None = None
    damping_diff_sigma: float | None = None
    mismatch: bool = False
    predicted_frequency_std_hz: float | None = None
    predicted_damping_std: float | None = None

    def to_dict(self) -> dict:
        m = self.measured

        def num(x):
            return None if x is None or not math.isfinite(x) else float(x)

        return {"whirl": self.whirl, "frequency_hz": None if m is None else float(m.frequency_hz),
                "damping_ratio": None if m is None else float(m.damping_ratio),
                "damping_std": None if m is None else num(m.damping_ratio_std),
                "frequency_std_hz": None if m is None else num(m.frequency_std_hz),
                "predicted_frequency_hz": num(self.predicted_frequency_hz),
                "predicted_damping_ratio": num(self.predicted_damping_ratio),
                "predicted_frequency_std_hz": num(self.predicted_frequency_std_hz),
                "predicted_damping_std": num(self.predicted_damping_std),
                "frequency_diff_sigma": num(self.frequency_diff_sigma),
                "damping_diff_sigma": num(self.damping_diff_sigma), "mismatch": self.mismatch}


@dataclass(frozen=True)
class StepAssessment:
    """What one step says (module docstring).

    Attributes
    ----------
    speed_m_s, rpm : float
        Measured mean tunnel and rotor speed.
    identification : IdentificationResult or None
    checks : tuple of ModeCheck
        Backward then forward.
    steps : tuple of StepModes
        Every step used for the extrapolation (the previous ones and this one).
    extrapolation : FlutterExtrapolation or None
    error : str
        Why the step could not be identified ("" if it was).
    """

    speed_m_s: float
    rpm: float
    identification: IdentificationResult | None
    checks: tuple = ()
    steps: tuple = ()
    extrapolation: FlutterExtrapolation | None = None
    error: str = ""

    def check(self, whirl: str) -> ModeCheck | None:
        return next((c for c in self.checks if c.whirl == whirl), None)

    @property
    def mismatch(self) -> bool:
        """Any whirl mode more than the threshold from its prediction."""
        return any(c.mismatch for c in self.checks)

    @property
    def step_modes(self) -> StepModes | None:
        """This step for the extrapolation of the next ones (None without a backward mode)."""
        b = self.check("backward")
        if b is None or b.measured is None:
            return None
        f = self.check("forward")
        return StepModes(self.speed_m_s, self.rpm, b.measured, None if f is None else f.measured)

    def to_dict(self) -> dict:
        ex = self.extrapolation
        return {"speed_m_s": float(self.speed_m_s), "rpm": float(self.rpm), "error": self.error,
                "modes": [c.to_dict() for c in self.checks], "mismatch": self.mismatch,
                "identification": None if self.identification is None else self.identification.to_dict(),
                "extrapolation": None if ex is None else ex.to_dict()}


def predicted_at(prediction: Mapping[str, object] | None, speed_m_s: float) -> list[dict]:
    """The predicted modes at a speed: ``[{frequency_hz, damping_ratio, whirl, frequency_std_hz,
    damping_std}]`` from the curves (the stds None for a prediction without its own uncertainty)."""
    out = []
    for name, obj in (prediction or {}).items():
        c = curve_of(obj)
        out.append(dict(frequency_hz=float(c.frequency_at(speed_m_s)), damping_ratio=float(c.damping_at(speed_m_s)),
                        whirl=str(name), frequency_std_hz=c.frequency_std_at(speed_m_s),
                        damping_std=c.damping_std_at(speed_m_s)))
    return out


def _check(whirl, mode, pred, sigma) -> ModeCheck:
    p = next((x for x in pred if x["whirl"] == whirl), None)
    if p is None:
        return ModeCheck(whirl, mode)
    pf, pz, pfs, pzs = p["frequency_hz"], p["damping_ratio"], p.get("frequency_std_hz"), p.get("damping_std")
    if mode is None:
        return ModeCheck(whirl, mode, pf, pz, predicted_frequency_std_hz=pfs, predicted_damping_std=pzs)
    fs, zs = mode.frequency_std_hz, mode.damping_ratio_std
    bad = is_mismatch(mode.frequency_hz, fs, pf, mode.damping_ratio, zs, pz, predicted_frequency_std_hz=pfs,
                      predicted_damping_std=pzs, sigma=sigma)
    return ModeCheck(whirl, mode, pf, pz, diff_sigma(mode.frequency_hz, fs, pf, pfs),
                     diff_sigma(mode.damping_ratio, zs, pz, pzs), bad, pfs, pzs)


def assess_identified(result: IdentificationResult | None, *, speed_m_s: float, rpm: float,
                      previous: Sequence[StepModes] = (), prediction: Mapping[str, object] | None = None,
                      critical_mode: str = "backward", mismatch_sigma: float = 3.0, confidence: float = 0.9,
                      error: str = "", **extrapolate_kwargs) -> StepAssessment:
    """:func:`assess_step` for a window already identified (``result`` None: it could not be)."""
    pred = predicted_at(prediction, speed_m_s)
    checks = tuple(_check(w, None if result is None else result.pick(w), pred, mismatch_sigma) for w in WHIRLS)
    here = StepAssessment(float(speed_m_s), float(rpm), result, checks, error=error).step_modes
    steps = tuple(previous) + ((here,) if here is not None else ())
    ex = None
    if len({round(s.speed_m_s, 2) for s in steps}) >= 2:
        curve = None if prediction is None else prediction.get(critical_mode)
        ex = extrapolate_flutter(steps, prediction=curve, confidence=confidence, **extrapolate_kwargs)
    return StepAssessment(float(speed_m_s), float(rpm), result, checks, steps, ex, error)


def assess_step(t_s, signals: Mapping[str, object], *, speed_m_s: float, rpm, previous: Sequence[StepModes] = (),
                prediction: Mapping[str, object] | None = None, taps_s: Sequence[float] | None = None,
                channel_kinds: Mapping[str, str] | None = None, method: str = "auto",
                band_hz: tuple[float, float] | None = None, rotation: str = "ccw_from_front",
                mismatch_sigma: float = 3.0, confidence: float = 0.9, **extrapolate_kwargs) -> StepAssessment:
    """Assess one step's window (module docstring).

    Parameters
    ----------
    t_s, signals : the window (uniform times [s], ``{channel: samples}``; pitch and yaw channels)
    speed_m_s : float
        Measured mean tunnel speed [m/s].
    rpm : float or array_like
        Measured rotor speed [rpm]: a number or one value per sample (its orders are removed).
    previous : sequence of StepModes
        The earlier steps (``StepAssessment.step_modes`` of each).
    prediction : mapping {"backward", "forward": curve-like}, optional
        The predicted whirl modes over speed (``v_m_s``, ``frequency_hz``, ``damping_ratio``).
    taps_s : sequence of float, optional
        When the rig tapped [s], in the window's time base.
    channel_kinds, method, band_hz, rotation : as :func:`whirlrig.analysis.identify.identify`
    mismatch_sigma : float
        Mismatch threshold in std (default 3).
    confidence : float
        Level of the V_crit interval (default 0.9).

    Returns
    -------
    StepAssessment (``error`` set and no modes when the window cannot be identified).
    """
    rpm_mean = float(np.mean(np.asarray(rpm, float)))
    kw = dict(method=method, rotation=rotation, rpm=rpm, channel_kinds=channel_kinds, taps_s=taps_s,
              prediction=predicted_at(prediction, speed_m_s))
    if band_hz is not None:
        kw["band_hz"] = tuple(band_hz)
    try:
        result, err = identify(t_s, signals, **kw), ""
    except (ValueError, np.linalg.LinAlgError, FloatingPointError) as e:
        result, err = None, f"identification failed: {e}"
    return assess_identified(result, speed_m_s=speed_m_s, rpm=rpm_mean, previous=previous, prediction=prediction,
                             mismatch_sigma=mismatch_sigma, confidence=confidence, error=err, **extrapolate_kwargs)

