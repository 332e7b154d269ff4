"""Scales on the reconstructed propeller data: chord, twist, polar lift slope and zero-lift angle.

The APC 15.75x13-3 geometry and the Clark-Y polars are reconstructions (the thesis only plots
them, ``predictions/data/README.md``), so their uncertainty is part of the prediction's. These
four rig keys (defaults: no change) let a study vary them like any other rig value:

``propeller.blade.chord_scale`` s_c
    c(r) -> s_c c(r). The section keeps its thickness and shape, so the area S = c t (or the
    tabulated area) scales with it too: a wider blade of the same thickness is heavier and stiffer
    in plane, and J1, J2 and the blade's mass follow (one consistent blade, not an aerodynamic-only
    chord).
``propeller.blade.twist_scale`` s_t
    gamma(r) -> s_t gamma(r), the tabulated chord-line blade angle, before the helix shift of
    ``pitch_m`` (a mis-read twist distribution, not a collective pitch error).
``propeller.airfoil.lift_slope_scale`` s_a and ``propeller.airfoil.zero_lift_shift_rad`` d
    Cl(alpha) -> s_a Cl(alpha - d), Cd(alpha) -> Cd(alpha - d), Cm(alpha) -> Cm(alpha - d):
    the lift slope scales by s_a about the zero-lift angle, which moves by d (d > 0: less lift at
    a given angle). Exactly: a_0' = s_a a_0(alpha - d) and alpha_L0' = alpha_L0 + d; the stall
    angle moves with d and Cl_max scales with s_a.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

__all__ = ["ScaledAirfoil", "scale_rotor", "SCALE_KEYS"]

#: rig keys (below ``propeller``) read here, with their "no change" values
SCALE_KEYS = {"blade.chord_scale": 1.0, "blade.twist_scale": 1.0, "airfoil.lift_slope_scale": 1.0,
              "airfoil.zero_lift_shift_rad": 0.0}


@dataclass(frozen=True)
class ScaledAirfoil:
    """An airfoil whose lift is scaled by ``lift_scale`` and whose polar is shifted by ``shift_rad``
    in angle of attack (module notes). Same interface as :class:`~.polars.Polar`."""

    base: Any
    lift_scale: float = 1.0
    shift_rad: float = 0.0

    @property
    def source(self) -> str:
        return f"{getattr(self.base, 'source', 'airfoil')} (lift x{self.lift_scale:g}, shifted {self.shift_rad:+g} rad)"

    def _a(self, alpha_rad):
        return np.asarray(alpha_rad, dtype=float) - self.shift_rad

    def coefficients(self, alpha_rad, re):
        cl, cd, cm = self.base.coefficients(self._a(alpha_rad), re)
        return self.lift_scale * cl, cd, cm

    def cl_cd(self, alpha_rad, re):
        cl, cd = self.base.cl_cd(self._a(alpha_rad), re)
        return self.lift_scale * cl, cd

    def lift_slope(self, alpha_rad, re):
        return self.lift_scale * self.base.lift_slope(self._a(alpha_rad), re)

    def zero_lift_angle(self, re):
        return self.base.zero_lift_angle(re) + self.shift_rad

    def re_range(self) -> tuple[float, float]:
        return self.base.re_range()

    def alpha_range_rad(self) -> tuple[float, float]:
        lo, hi = self.base.alpha_range_rad()
        return lo + self.shift_rad, hi + self.shift_rad

    def re_clamped(self, re):
        return self.base.re_clamped(re)

    def alpha_clamped(self, alpha_rad):
        return self.base.alpha_clamped(self._a(alpha_rad))


def _get(section, key: str, default: float) -> float:
    value = getattr(section, key, None) if section is not None else None
    return default if value is None else float(value)


def scale_rotor(rotor, propeller, aspect_ratio_fn):
    """``rotor`` with the scales of the rig's ``propeller`` section applied (the same rotor when all
    are at their "no change" values). ``aspect_ratio_fn(rotor)`` recomputes eq. A.6's aspect ratio."""
    s_c = _get(propeller.blade, "chord_scale", 1.0)
    s_t = _get(propeller.blade, "twist_scale", 1.0)
    s_a = _get(propeller.airfoil, "lift_slope_scale", 1.0)
    d = _get(propeller.airfoil, "zero_lift_shift_rad", 0.0)
    out = rotor
    if (s_c, s_t) != (1.0, 1.0) and rotor.table is not None:
        t = rotor.table
        table = replace(t, chord_m=s_c * t.chord_m, twist_rad=s_t * t.twist_rad,
                        area_m2=None if t.area_m2 is None else s_c * t.area_m2)
        out = replace(out, table=table, _interp={})
        out = replace(out, aspect_ratio=aspect_ratio_fn(out), _interp=out._interp)
    if (s_a, d) != (1.0, 0.0):
        out = replace(out, airfoil=ScaledAirfoil(out.airfoil, s_a, d), _interp=out._interp)
    return out
