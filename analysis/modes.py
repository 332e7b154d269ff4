"""What an identification returns: :class:`Mode` and :class:`IdentificationResult`.

Which whirl mode is "the" backward (forward) one (:meth:`IdentificationResult.pick`): with a
prediction given, the mode of that tag nearest the predicted one (frequency and damping, each in
units of its scale); otherwise the least-damped one of that tag, the one that matters for
stability. Every reported mode has already passed the plausibility checks of the identification
(damping within the structure's range, stable over model orders and record halves, not a line).
"""

from __future__ import annotations

import math
import types
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from ..base.whirl import amplitude_ratio, classify_whirl, whirl_phase_deg
from .channels import whirl_channel

__all__ = ["Mode", "IdentificationResult", "modal_response", "mode_field", "undamped_looking",
           "whirl_fields"]


def _num(x):
    return None if x is None or (isinstance(x, float) and not math.isfinite(x)) else float(x)


@dataclass(frozen=True)
class Mode:
    """One identified mode.

    Attributes
    ----------
    frequency_hz : float
        Damped frequency ``Im(lambda) / 2 pi`` [Hz] (thesis eq. 3.128-3.130).
    damping_ratio : float
        ``zeta = -Re(lambda) / |lambda|`` [-], signed: negative for a growing mode.
    shape : tuple of complex
        Complex amplitude of the mode on each channel (eigenvalue with
        positive imaginary part), in the order of ``channels``.
    channels : tuple of str
        Channel names of ``shape``.
    whirl : {"backward", "forward", "unknown"}
        From the pitch and yaw components
        (:func:`whirlrig.base.whirl.classify_whirl`); "unknown"
        without both pitch and yaw channels, or for a planar mode.
    method : str
        Method that produced the estimate.
    frequency_std_hz, damping_ratio_std : float
        One-sigma uncertainty [Hz], [-] (nan if it could not be estimated).
    crb_ratio : float or None
        ``damping_ratio_std`` over the Cramer-Rao bound (free decays only).
    phase_deg : float or None
        ``Delta`` = phase lag of yaw behind pitch [deg] (None without both).
    amplitude_ratio : float or None
        ``R = |psi| / (|theta| + |psi|)`` (eq. 3.142).
    """

    frequency_hz: float
    damping_ratio: float
    shape: tuple
    channels: tuple
    whirl: str
    method: str
    frequency_std_hz: float
    damping_ratio_std: float
    crb_ratio: float | None = None
    phase_deg: float | None = None
    amplitude_ratio: float | None = None

    @property
    def lam(self) -> complex:
        """Eigenvalue ``sigma + i omega`` [1/s]."""
        w = 2 * math.pi * self.frequency_hz
        return complex(-self.damping_ratio * w / math.sqrt(1 - self.damping_ratio**2), w)

    @property
    def decay_rate_1_s(self) -> float:
        """``sigma = Re(lambda) = -zeta omega_d / sqrt(1 - zeta^2)`` [1/s] (negative: stable)."""
        return self.lam.real

    @property
    def damping_std(self) -> float:
        """The damping ratio's standard deviation (``damping_ratio_std``) [-]."""
        return self.damping_ratio_std

    def to_dict(self) -> dict:
        """JSON-ready summary (the ``whirl identify --json`` entry)."""
        return {
            "frequency_hz": float(self.frequency_hz),
            "damping_ratio": float(self.damping_ratio),
            "damping_std": _num(self.damping_ratio_std),
            "whirl": self.whirl,
            "method": self.method,
            "frequency_std_hz": _num(self.frequency_std_hz),
            "damping_ratio_std": _num(self.damping_ratio_std),
            "crb_ratio": _num(self.crb_ratio),
            "phase_deg": _num(self.phase_deg),
            "amplitude_ratio": _num(self.amplitude_ratio),
        }


def mode_field(m, name, default=None):
    """A field of a mode-like: a mapping's key or an object's attribute (``default`` if absent)."""
    if isinstance(m, Mapping):
        return m.get(name, default)
    return getattr(m, name, default)


@dataclass(frozen=True)
class IdentificationResult:
    """What :func:`whirlrig.analysis.identify.identify` found.

    Attributes
    ----------
    modes : tuple of Mode
        The modes it stands behind, by increasing frequency.
    method : str
        The method actually run (``"auto"`` resolved).
    order : int or None
        Model order selected (state-space methods): the lowest order of the
        diagram at which every reported mode is present.
    excitation : {"free_decay", "ambient"}
    window_s : (float, float)
        Time window identified [s].
    diagnostics : Mapping
        Read-only details: decimated rate, decay windows, rejected candidates
        with the reason, lines and rotor orders removed, number of clusters,
        noise floor, and for a free decay ``uncertainty`` ...
    warnings : tuple of str
        What the caller must know about the result (e.g. a method that is biased on this data).
    prediction : tuple
        The predicted modes given to the identification (mode-likes with ``frequency_hz``,
        ``damping_ratio`` and ``whirl``), used by :meth:`pick`.
    oscillations : tuple of Oscillation
        Stationary whirling lines in the band, not reported as modes: at a predicted whirl mode,
        a limit cycle until shown otherwise (:mod:`whirlrig.analysis.oscillation`).
    """

    modes: tuple
    method: str
    order: int | None
    excitation: str
    window_s: tuple
    diagnostics: Mapping = field(default_factory=lambda: types.MappingProxyType({}))
    warnings: tuple = ()
    prediction: tuple = ()
    oscillations: tuple = ()

    def pick(self, whirl: str) -> Mode | None:
        """The mode of this whirl tag that stands for it (module docstring), or None."""
        cands = [m for m in self.modes if m.whirl == whirl]
        if not cands:
            return None
        pred = next((p for p in self.prediction if (mode_field(p, "whirl") or mode_field(p, "name")) == whirl), None)
        if pred is not None:
            fp, zp = float(mode_field(pred, "frequency_hz")), float(mode_field(pred, "damping_ratio"))
            return min(cands, key=lambda m: abs(m.frequency_hz / fp - 1) / 0.05
                       + abs(m.damping_ratio - zp) / max(0.01, abs(zp)))
        return min(cands, key=lambda m: m.damping_ratio)

    def by_whirl(self, whirl: str) -> Mode | None:
        """Same as :meth:`pick` (kept for the callers of the first release)."""
        return self.pick(whirl)

    @property
    def backward(self) -> Mode | None:
        return self.pick("backward")

    @property
    def forward(self) -> Mode | None:
        return self.pick("forward")

    def to_dict(self) -> dict:
        return {"modes": [m.to_dict() for m in self.modes], "method": self.method, "order": self.order,
                "excitation": self.excitation, "window_s": list(self.window_s), "warnings": list(self.warnings),
                "oscillations": [o.to_dict() for o in self.oscillations]}


def undamped_looking(m) -> bool:
    """The damping is within 3 std (and 0.01 %) of zero: a line, a forced response or a mode at the
    stability boundary, which the identification's line and coherence tests tell apart."""
    return abs(m.damping_ratio) <= 3 * m.damping_ratio_std + 1e-4


def modal_response(modes: Sequence[Mode], tt: np.ndarray):
    """The free response ``sum_k Re(shape_k e^{lambda_k t})`` of ``modes`` at times ``tt`` [s],
    counted from the sample their complex shapes (fitted amplitudes) refer to: (channels, len(tt)),
    or 0.0 for no mode."""
    return sum((np.real(np.outer(np.asarray(m.shape, complex), np.exp(m.lam * np.asarray(tt)))) for m in modes), 0.0)


def whirl_fields(shape: np.ndarray, channels: Sequence[str], rotation: str):
    """(whirl tag, Delta [deg], R) of a shape on these channels (pitch and yaw needed for a tag)."""
    axes = [whirl_channel(c) for c in channels]
    if "pitch" in axes and "yaw" in axes:
        th = complex(shape[axes.index("pitch")])
        ps = complex(shape[axes.index("yaw")])
        return classify_whirl(th, ps, rotation), whirl_phase_deg(th, ps), amplitude_ratio(th, ps)
    return "unknown", None, None
