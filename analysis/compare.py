"""Measured against predicted whirl modes at one tunnel step.

:func:`compare_with_prediction` pairs each identified mode with a predicted
one and returns the differences in frequency and damping, also in units of the
measurement's std (so that "the backward mode is 3 sigma less damped than
predicted" can drive a hold/stop decision in the procedure).

Pairing: by whirl tag where both sides carry one (``"backward"``/
``"forward"``; the predictions may call it ``name``), then the remaining modes
by an optimal one-to-one assignment on the relative frequency difference
(:func:`scipy.optimize.linear_sum_assignment`), pairs further apart than
``max_frequency_diff_rel`` left unmatched.

The predicted modes are duck-typed (attributes or mapping keys
``frequency_hz``, ``damping_ratio`` and ``whirl`` or ``name``), so this module
does not import the predictions package.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np
from scipy.optimize import linear_sum_assignment

__all__ = ["ModeComparison", "Comparison", "compare_with_prediction", "pick_mode"]


def _get(m, name, default=None):
    if isinstance(m, Mapping):
        return m.get(name, default)
    return getattr(m, name, default)


def _tag(m) -> str:
    t = _get(m, "whirl") or _get(m, "name") or "unknown"
    return t if t in ("backward", "forward") else "unknown"


@dataclass(frozen=True)
class ModeComparison:
    """One measured mode against its predicted counterpart.

    Attributes
    ----------
    whirl : str
        ``"backward"``, ``"forward"`` or ``"unknown"`` (the tag that paired them).
    measured_frequency_hz, predicted_frequency_hz : float
    measured_damping_ratio, predicted_damping_ratio : float
    frequency_diff_hz : float
        Measured minus predicted [Hz].
    frequency_diff_rel : float
        Relative to the prediction [-].
    damping_diff : float
        Measured minus predicted damping ratio [-].
    damping_diff_sigma : float
        ``damping_diff`` over the measurement's damping std (nan without std).
    frequency_diff_sigma : float
        ``frequency_diff_hz`` over the measurement's frequency std.
    measured, predicted : object
        The paired objects.
    """

    whirl: str
    measured_frequency_hz: float
    predicted_frequency_hz: float
    measured_damping_ratio: float
    predicted_damping_ratio: float
    frequency_diff_hz: float
    frequency_diff_rel: float
    damping_diff: float
    damping_diff_sigma: float
    frequency_diff_sigma: float
    measured: object = None
    predicted: object = None

    def to_dict(self) -> dict:
        def n(x):
            return None if not math.isfinite(x) else float(x)

        return {k: (n(v) if isinstance(v, float) else v) for k, v in (
            ("whirl", self.whirl), ("measured_frequency_hz", self.measured_frequency_hz),
            ("predicted_frequency_hz", self.predicted_frequency_hz),
            ("measured_damping_ratio", self.measured_damping_ratio),
            ("predicted_damping_ratio", self.predicted_damping_ratio),
            ("frequency_diff_hz", self.frequency_diff_hz), ("frequency_diff_rel", self.frequency_diff_rel),
            ("damping_diff", self.damping_diff), ("damping_diff_sigma", self.damping_diff_sigma),
            ("frequency_diff_sigma", self.frequency_diff_sigma))}


@dataclass(frozen=True)
class Comparison:
    """All pairs of one step, plus what could not be paired."""

    pairs: tuple
    unmatched_measured: tuple
    unmatched_predicted: tuple

    def by_whirl(self, whirl: str) -> ModeComparison | None:
        return next((p for p in self.pairs if p.whirl == whirl), None)

    def to_dict(self) -> dict:
        return {"pairs": [p.to_dict() for p in self.pairs],
                "unmatched_measured": [float(_get(m, "frequency_hz")) for m in self.unmatched_measured],
                "unmatched_predicted": [float(_get(m, "frequency_hz")) for m in self.unmatched_predicted]}


def _pair(meas, pred, whirl) -> ModeComparison:
    fm, zm = float(_get(meas, "frequency_hz")), float(_get(meas, "damping_ratio"))
    fp, zp = float(_get(pred, "frequency_hz")), float(_get(pred, "damping_ratio"))
    fs = _get(meas, "frequency_std_hz")
    zs = _get(meas, "damping_ratio_std")
    fs = float(fs) if fs is not None else float("nan")
    zs = float(zs) if zs is not None else float("nan")
    df, dz = fm - fp, zm - zp
    return ModeComparison(
        whirl=whirl, measured_frequency_hz=fm, predicted_frequency_hz=fp, measured_damping_ratio=zm,
        predicted_damping_ratio=zp, frequency_diff_hz=df, frequency_diff_rel=df / fp if fp else float("nan"),
        damping_diff=dz, damping_diff_sigma=dz / zs if zs and math.isfinite(zs) and zs > 0 else float("nan"),
        frequency_diff_sigma=df / fs if fs and math.isfinite(fs) and fs > 0 else float("nan"),
        measured=meas, predicted=pred,
    )


def compare_with_prediction(step_modes, prediction_at_v: Sequence[object], *,
                            max_frequency_diff_rel: float = 0.3) -> Comparison:
    """Differences in frequency and damping between measured and predicted modes.

    Parameters
    ----------
    step_modes : sequence of mode-like, or an object with ``backward``/``forward``
        The identified modes of the step (e.g. ``IdentificationResult.modes``
        or a :class:`whirlrig.analysis.extrapolate.StepModes`).
    prediction_at_v : sequence of mode-like
        The predicted modes at the measured speed and rpm (``frequency_hz``,
        ``damping_ratio``, ``whirl`` or ``name``).
    max_frequency_diff_rel : float
        Untagged pairs further apart than this (relative) are not paired.

    Returns
    -------
    Comparison
    """
    if not (max_frequency_diff_rel > 0):
        raise ValueError(f"max_frequency_diff_rel must be positive, got {max_frequency_diff_rel!r}")
    if hasattr(step_modes, "backward") and hasattr(step_modes, "forward") and not isinstance(step_modes, (list, tuple)):
        measured = [m for m in (step_modes.backward, step_modes.forward) if m is not None]
        tags = {id(step_modes.backward): "backward", id(step_modes.forward): "forward"}
    else:
        measured = list(step_modes)
        tags = {}
    predicted = list(prediction_at_v)
    for i, m in enumerate(measured):
        for k in ("frequency_hz", "damping_ratio"):
            if _get(m, k) is None:
                raise ValueError(f"measured mode {i} has no {k}")
    for i, m in enumerate(predicted):
        for k in ("frequency_hz", "damping_ratio"):
            if _get(m, k) is None:
                raise ValueError(f"predicted mode {i} has no {k}")

    def mtag(m):
        return tags.get(id(m)) or _tag(m)

    pairs = []
    left_m, left_p = list(measured), list(predicted)
    for w in ("backward", "forward"):
        cm = [m for m in left_m if mtag(m) == w]
        cp = [p for p in left_p if _tag(p) == w]
        if cm and cp:
            # several measured modes with one tag: the nearest in frequency
            p = cp[0]
            m = min(cm, key=lambda x: abs(float(_get(x, "frequency_hz")) - float(_get(p, "frequency_hz"))))
            pairs.append(_pair(m, p, w))
            left_m.remove(m)
            left_p.remove(p)
    if left_m and left_p:
        fm = np.array([float(_get(m, "frequency_hz")) for m in left_m])
        fp = np.array([float(_get(p, "frequency_hz")) for p in left_p])
        cost = np.abs(fm[:, None] - fp[None, :]) / fp[None, :]
        rows, cols = linear_sum_assignment(cost)
        used_m, used_p = set(), set()
        for r, c in zip(rows, cols):
            if cost[r, c] <= max_frequency_diff_rel:
                w = _tag(left_p[c]) if _tag(left_p[c]) != "unknown" else mtag(left_m[r])
                pairs.append(_pair(left_m[r], left_p[c], w))
                used_m.add(r)
                used_p.add(c)
        left_m = [m for i, m in enumerate(left_m) if i not in used_m]
        left_p = [p for i, p in enumerate(left_p) if i not in used_p]
    pairs.sort(key=lambda p: p.measured_frequency_hz)
    return Comparison(tuple(pairs), tuple(left_m), tuple(left_p))


def _strength(m) -> float:
    """Amplitude of a mode in its window (norm of its complex shape over the channels)."""
    try:
        return float(np.linalg.norm(np.abs(np.asarray(m.shape, dtype=complex))))
    except (TypeError, ValueError):
        return 0.0


def _rel_std(m) -> float:
    s = m.damping_ratio_std
    return s / max(abs(m.damping_ratio), 1e-6) if s is not None and math.isfinite(s) else math.inf


def pick_mode(cands: Sequence, f_expected_hz: float | None = None, free_decay: bool = True,
              window_rel: float = 0.3):
    """The estimate of one mode among several identified poles (None if there is none).

    Poles further than ``window_rel`` (relative) from the expected (predicted) frequency are left
    out when others are nearer. On a free decay the strongest pole wins (the largest amplitude:
    a tap excites the physical modes, the spurious poles of the identification are weak); on
    ambient data the pole nearest the expected frequency, or without one the best-determined (the
    smallest relative damping std).
    """
    cands = list(cands)
    if not cands:
        return None
    if f_expected_hz is not None:
        near = [m for m in cands if abs(m.frequency_hz - f_expected_hz) <= window_rel * f_expected_hz]
        cands = near or cands
    if free_decay:
        return max(cands, key=lambda m: (_strength(m), -_rel_std(m)))
    if f_expected_hz is not None:
        return min(cands, key=lambda m: abs(m.frequency_hz - f_expected_hz))
    return min(cands, key=_rel_std)
