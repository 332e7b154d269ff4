"""Sustained oscillations at a whirl mode: the limit cycles a line test would hide (issue 10).

A stationary narrow line in the band that is not a rotor order is no mode, and the identification
removes it (:mod:`whirlrig.analysis.lines`). But a whirl mode beyond its flutter speed grows until a
nonlinearity holds it (friction, the pylon's stops, the twin's soft amplitude limit,
:mod:`whirlrig.drivers.sim.whirl`): a limit cycle, which *is* a stationary sinusoid of constant
amplitude and phase. No test on one record tells it from an external line. The physics does: a line
that whirls in the sense of a predicted whirl mode, at that mode's frequency, on a rig whose
whirl modes are what shakes it, is a limit cycle until shown otherwise. It is reported (and the
procedure's damping criterion trips on it), never dropped silently.

Decisions (physics, written here because no equation of the thesis covers them):

* **Whirl sense from the line's own amplitudes.** The line test's mean complex amplitude per channel
  is the line's shape; :func:`whirlrig.base.whirl.classify_whirl` tags it as a mode's shape is
  tagged (Delta of yaw behind pitch, eq. 3.142's R). A planar ("unknown") line is not a whirl limit
  cycle.
* **"At the mode" means nearer that predicted mode than ``MAX_RELATIVE_OFFSET`` (25 %) of its
  frequency, and of the same whirl sense.** The prior model's frequencies are uncertain by tens of
  percent until a ground test measures them (the brief); the backward and forward modes of this rig
  are 40-50 % apart, so 25 % cannot take one for the other. Without a prediction every whirling line
  is reported, with no mode named.
"""

from __future__ import annotations

import cmath
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .modes import mode_field, whirl_fields

__all__ = ["MAX_RELATIVE_OFFSET", "Oscillation", "sustained_oscillations"]

#: largest |f_line - f_pred| / f_pred of a line "at" a predicted whirl mode (module docstring)
MAX_RELATIVE_OFFSET = 0.25


@dataclass(frozen=True)
class Oscillation:
    """A stationary whirling line in the band (module docstring).

    ``near_mode``: the predicted whirl mode it sits at (its name), None when no prediction was given
    or none is near; ``amplitude``: per channel, in the channel's unit; ``power_over_background``: the
    line test's line-to-background power ratio summed over channels."""

    frequency_hz: float
    whirl: str
    whirl_phase_deg: float | None
    amplitude: tuple
    power_over_background: float
    near_mode: str | None = None
    predicted_frequency_hz: float | None = None

    def describe(self) -> str:
        at = ("" if self.near_mode is None else
              f" where the {self.near_mode} mode is predicted ({self.predicted_frequency_hz:.3f} Hz)")
        return (f"sustained {self.whirl}-whirl oscillation at {self.frequency_hz:.3f} Hz "
                f"({self.power_over_background:.0f}x the background){at}: a limit cycle (flutter) or an external "
                "line; it passed the line test and is not reported as a mode")

    def to_dict(self) -> dict:
        return {"frequency_hz": self.frequency_hz, "whirl": self.whirl, "whirl_phase_deg": self.whirl_phase_deg,
                "amplitude": list(self.amplitude), "power_over_background": self.power_over_background,
                "near_mode": self.near_mode, "predicted_frequency_hz": self.predicted_frequency_hz}


def _near(f_hz: float, whirl: str, prediction) -> tuple[str | None, float | None]:
    best = None
    for m in prediction:
        name = mode_field(m, "whirl") or mode_field(m, "name")
        fp = mode_field(m, "frequency_hz")
        if name != whirl or fp is None or not math.isfinite(float(fp)):
            continue
        off = abs(f_hz - float(fp)) / float(fp)
        if off <= MAX_RELATIVE_OFFSET and (best is None or off < best[0]):
            best = (off, name, float(fp))
    return (None, None) if best is None else best[1:]


def sustained_oscillations(line_tests: Iterable[Mapping], channels: Sequence[str], rotation: str,
                           prediction: Sequence[object] = (), *, resolution_hz: float = 0.0) -> tuple[Oscillation, ...]:
    """The whirling stationary lines among ``line_tests`` (:meth:`whirlrig.analysis.lines.LineTest.to_dict`
    records; those with ``is_line``), strongest first, one per ``resolution_hz``.

    ``prediction``: mode-likes (``frequency_hz``, ``whirl``) at the record's operating point; with
    it, each oscillation names the predicted whirl mode it sits at (module docstring)."""
    found: list[Oscillation] = []
    for x in sorted((x for x in line_tests if x.get("is_line") and x.get("amplitude")),
                    key=lambda x: -float(x.get("power_over_background", 0.0))):
        f = float(x["frequency_hz"])
        if any(abs(f - o.frequency_hz) <= resolution_hz for o in found):
            continue
        shape = np.array([cmath.rect(a, math.radians(ph)) for a, ph in zip(x["amplitude"], x["phase_deg"])])
        whirl, delta, _r = whirl_fields(shape, channels, rotation)
        if whirl not in ("backward", "forward"):
            continue
        near, fp = _near(f, whirl, prediction)
        found.append(Oscillation(f, whirl, None if delta is None else float(delta),
                                 tuple(float(a) for a in x["amplitude"]), float(x["power_over_background"]), near, fp))
    return tuple(found)
