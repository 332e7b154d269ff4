"""Blade-section aerodynamics: tabulated airfoil polars and a linear lift model.

Two airfoil models share one interface (the ``Airfoil`` protocol) so that the
BEMT (:mod:`whirlrig.predictions.bemt`) and the whirl models never ask which
one they have:

* :class:`Polar` -- Cl, Cd, Cm tabulated against the angle of attack and the
  Reynolds number (the APC 15.75x13-3's Clark-Y, ``predictions/data/clarky_polars.csv``,
  made by ``predictions/data/make_polars.py`` with NeuralFoil);
* :class:`LinearAirfoil` -- Cl = a (alpha - alpha_L0), constant Cd and Cm
  (the de Gaudemaris test case, thesis Table 3.1).

Angle convention
----------------
``alpha`` is the geometric angle of attack of the airfoil's reference line
(the chord line of the coordinates the polar was computed for), i.e. the
``gamma - phi_0`` of eq. 3.124 when the blade twist gamma is measured from the
same line. The *zero-lift angle* ``alpha_L0`` is the signed angle at which Cl
vanishes (negative for a positively cambered airfoil). The thesis writes
alpha = gamma - phi_0 - alpha_0 for the angle *from zero lift*; with our sign
that angle is ``gamma - phi_0 - alpha_L0``.

Only :func:`load_polar` touches files; :class:`Polar` itself is a pure table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np

from ..base.errors import ConfigError
from .tables import read_numeric_table

__all__ = ["Airfoil", "Polar", "LinearAirfoil", "load_polar", "polar_from_arrays"]

#: half-width of the window of the local least-squares lift slope [deg]
SLOPE_WINDOW_DEG = 1.0


class Airfoil(Protocol):
    """What the BEMT and the aerodynamic matrices need from a blade section."""

    def coefficients(self, alpha_rad, re) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(Cl, Cd, Cm) at the angles of attack [rad] and Reynolds numbers [-] (broadcast)."""

    def lift_slope(self, alpha_rad, re) -> np.ndarray:
        """Local lift-curve slope dCl/dalpha [1/rad]."""

    def zero_lift_angle(self, re) -> np.ndarray:
        """Zero-lift angle alpha_L0 [rad] (signed, from the reference line)."""

    def re_range(self) -> tuple[float, float]:
        """Reynolds numbers covered without clamping."""

    def alpha_range_rad(self) -> tuple[float, float]:
        """Angles of attack covered without clamping [rad]."""


@dataclass(frozen=True)
class LinearAirfoil:
    """Linear lift, constant drag and moment (thesis Table 3.1).

    Attributes
    ----------
    lift_slope_1_rad : a_0 [1/rad]
    zero_lift_angle_rad : alpha_L0 [rad], the angle where Cl = 0 (0 for Table 3.1)
    drag_coefficient, moment_coefficient : Cd and Cm [-]
    """

    lift_slope_1_rad: float
    zero_lift_angle_rad: float = 0.0
    drag_coefficient: float = 0.0
    moment_coefficient: float = 0.0

    def coefficients(self, alpha_rad, re=None):
        a = np.asarray(alpha_rad, dtype=float)
        shape = np.broadcast(a, np.asarray(1.0 if re is None else re)).shape
        cl = np.broadcast_to(self.lift_slope_1_rad * (a - self.zero_lift_angle_rad), shape).copy()
        cd = np.full(shape, float(self.drag_coefficient))
        cm = np.full(shape, float(self.moment_coefficient))
        return cl, cd, cm

    def cl_cd(self, alpha_rad, re=None):
        """(Cl, Cd) only: the BEMT residual's fast path."""
        cl, cd, _ = self.coefficients(alpha_rad, re)
        return cl, cd

    def lift_slope(self, alpha_rad, re=None):
        shape = np.broadcast(np.asarray(alpha_rad, dtype=float), np.asarray(1.0 if re is None else re)).shape
        return np.full(shape, float(self.lift_slope_1_rad))

    def zero_lift_angle(self, re=None):
        return np.full(np.shape(1.0 if re is None else re), float(self.zero_lift_angle_rad))

    def re_range(self) -> tuple[float, float]:
        return (0.0, math.inf)

    def alpha_range_rad(self) -> tuple[float, float]:
        return (-math.inf, math.inf)


@dataclass(frozen=True)
class Polar:
    """Cl, Cd, Cm tabulated on a grid of angle of attack x Reynolds number.

    Interpolation is bilinear in alpha and log(Re) (the stored tables are at
    0.25 deg, fine enough that a cubic buys nothing; bilinear keeps the BEMT
    residual continuous and the lookup fast). Outside the table both
    variables are *clamped* to the nearest edge: :meth:`re_clamped` and
    :meth:`alpha_clamped` tell which inputs were, and the BEMT reports them.

    The lift slope is a local least-squares slope of Cl over a window of
    +-``SLOPE_WINDOW_DEG`` (triangular weights), computed once per Reynolds
    row and interpolated like the coefficients: the XFOIL/NeuralFoil polars
    at low Reynolds numbers have 0.25-deg wiggles that a plain finite
    difference would turn into a noisy a_0.

    Attributes
    ----------
    re : (n_re,) Reynolds numbers of the rows, increasing [-]
    alpha_rad : (n_alpha,) angles of attack, increasing [rad]
    cl, cd, cm : (n_re, n_alpha) coefficient tables [-]
    source : where the table came from (file name), for messages
    """

    re: np.ndarray
    alpha_rad: np.ndarray
    cl: np.ndarray
    cd: np.ndarray
    cm: np.ndarray
    source: str = "<arrays>"
    _log_re: np.ndarray | None = field(default=None, repr=False, compare=False)
    _slope: np.ndarray | None = field(default=None, repr=False, compare=False)
    _alpha_l0: np.ndarray | None = field(default=None, repr=False, compare=False)

    def __post_init__(self):
        """Validate only (the instance is immutable); :meth:`from_tables` normalises and derives."""
        re, al = self.re, self.alpha_rad
        arrays = (re, al, self.cl, self.cd, self.cm)
        if not all(isinstance(a, np.ndarray) for a in arrays) or re.ndim != 1 or al.ndim != 1 or len(al) < 2:
            raise ValueError(f"{self.source}: polar needs a 1-D Reynolds array and at least 2 angles (numpy arrays)")
        for name, t in zip(("cl", "cd", "cm"), arrays[2:]):
            if t.shape != (len(re), len(al)):
                raise ValueError(f"{self.source}: table {name} has shape {t.shape}, expected {(len(re), len(al))}")
        if np.any(np.diff(re) <= 0) or np.any(np.diff(al) <= 0) or np.any(re <= 0):
            raise ValueError(f"{self.source}: Reynolds numbers and angles must be positive/increasing")
        if len(re) < 2 or self._log_re is None or self._slope is None or self._alpha_l0 is None:
            raise ValueError(f"{self.source}: build a Polar with Polar.from_tables (it derives the lookup tables)")

    @classmethod
    def from_tables(cls, re, alpha_rad, cl, cd, cm, source: str = "<arrays>") -> "Polar":
        """The polar of coefficient tables (n_re, n_alpha): read-only float arrays, a single Reynolds row
        duplicated (no Re dependence, bilinear still works), the smoothed lift slope and the zero-lift angles."""
        re = np.asarray(re, dtype=float)
        al = np.asarray(alpha_rad, dtype=float)
        tabs = [np.asarray(t, dtype=float) for t in (cl, cd, cm)]
        if re.ndim == 1 and len(re) == 1 and all(t.ndim == 2 and t.shape[0] == 1 for t in tabs):
            re = np.array([re[0], re[0] * math.e])
            tabs = [np.vstack([t, t]) for t in tabs]
        ok = re.ndim == 1 and al.ndim == 1 and len(al) >= 2 and all(t.shape == (len(re), len(al)) for t in tabs)
        if not ok:   # let the constructor name the problem
            return cls(re, al, *tabs, source=source, _log_re=np.zeros(0), _slope=np.zeros(0), _alpha_l0=np.zeros(0))
        slope = np.vstack([_local_slope(al, row, math.radians(SLOPE_WINDOW_DEG)) for row in tabs[0]])
        l0 = np.array([_zero_lift(al, row, s) for row, s in zip(tabs[0], slope)])
        arrays = [re, al, *tabs, np.log(re), slope, l0]
        for v in arrays:
            v.setflags(write=False)
        return cls(*arrays[:5], source=source, _log_re=arrays[5], _slope=arrays[6], _alpha_l0=arrays[7])

    # -- lookup -------------------------------------------------------------------------
    def _index(self, alpha_rad, re):
        a = np.asarray(alpha_rad, dtype=float)
        r = np.asarray(re, dtype=float)
        if a.shape != r.shape:
            a, r = np.broadcast_arrays(a, r)
        al = self.alpha_rad
        ac = np.minimum(np.maximum(a, al[0]), al[-1])
        ia = np.minimum(np.searchsorted(al, ac, side="right") - 1, len(al) - 2)
        ta = (ac - al[ia]) / (al[ia + 1] - al[ia])
        lr = self._log_re
        with np.errstate(divide="ignore", invalid="ignore"):
            lrc = np.minimum(np.maximum(np.log(np.maximum(r, 1e-300)), lr[0]), lr[-1])
        ir = np.minimum(np.searchsorted(lr, lrc, side="right") - 1, len(lr) - 2)
        tr = (lrc - lr[ir]) / (lr[ir + 1] - lr[ir])
        return ia, ta, ir, tr

    @staticmethod
    def _bilinear(tab, ia, ta, ir, tr):
        t0 = tab[ir, ia] * (1.0 - ta) + tab[ir, ia + 1] * ta
        t1 = tab[ir + 1, ia] * (1.0 - ta) + tab[ir + 1, ia + 1] * ta
        return t0 * (1.0 - tr) + t1 * tr

    def coefficients(self, alpha_rad, re):
        """(Cl, Cd, Cm) at ``alpha_rad`` [rad] and ``re`` [-] (broadcast; clamped to the table)."""
        idx = self._index(alpha_rad, re)
        return (self._bilinear(self.cl, *idx), self._bilinear(self.cd, *idx), self._bilinear(self.cm, *idx))

    def cl_cd(self, alpha_rad, re):
        """(Cl, Cd) only: the BEMT residual's fast path."""
        idx = self._index(alpha_rad, re)
        return self._bilinear(self.cl, *idx), self._bilinear(self.cd, *idx)

    def lift_slope(self, alpha_rad, re):
        """Smoothed local lift-curve slope dCl/dalpha [1/rad] (see class notes)."""
        return self._bilinear(self._slope, *self._index(alpha_rad, re))

    def zero_lift_angle(self, re):
        """Zero-lift angle alpha_L0(Re) [rad]: the rising zero crossing of Cl nearest alpha = 0,
        interpolated linearly in log(Re) between rows, clamped outside."""
        lr = np.clip(np.log(np.maximum(np.asarray(re, dtype=float), 1e-300)), self._log_re[0], self._log_re[-1])
        return np.interp(lr, self._log_re, self._alpha_l0)

    def re_range(self) -> tuple[float, float]:
        return (float(self.re[0]), float(self.re[-1]))

    def alpha_range_rad(self) -> tuple[float, float]:
        return (float(self.alpha_rad[0]), float(self.alpha_rad[-1]))

    def re_clamped(self, re) -> np.ndarray:
        """True where ``re`` lies outside the table's Reynolds range (so it was clamped)."""
        r = np.asarray(re, dtype=float)
        return (r < self.re[0] * (1 - 1e-9)) | (r > self.re[-1] * (1 + 1e-9))

    def alpha_clamped(self, alpha_rad) -> np.ndarray:
        """True where ``alpha_rad`` lies outside the table's angle range (so it was clamped)."""
        a = np.asarray(alpha_rad, dtype=float)
        return (a < self.alpha_rad[0] - 1e-12) | (a > self.alpha_rad[-1] + 1e-12)


def _local_slope(alpha: np.ndarray, cl: np.ndarray, half_width: float) -> np.ndarray:
    """Weighted least-squares slope of cl(alpha) in a window of +-half_width around each point."""
    d = alpha[None, :] - alpha[:, None]
    w = np.clip(1.0 - np.abs(d) / half_width, 0.0, None)
    # always keep the two nearest neighbours so that a coarse table still gets a slope
    n = len(alpha)
    i = np.arange(n)
    for off in (-1, 1):
        j = np.clip(i + off, 0, n - 1)
        w[i, j] = np.maximum(w[i, j], 0.5)
    w[i, i] = np.maximum(w[i, i], 1.0)
    sw = w.sum(axis=1)
    am = (w * alpha[None, :]).sum(axis=1) / sw
    cm = (w * cl[None, :]).sum(axis=1) / sw
    da = alpha[None, :] - am[:, None]
    num = (w * da * (cl[None, :] - cm[:, None])).sum(axis=1)
    den = (w * da * da).sum(axis=1)
    return num / den


def _zero_lift(alpha: np.ndarray, cl: np.ndarray, slope: np.ndarray) -> float:
    """Rising zero crossing of cl nearest alpha = 0; tangent extrapolation if Cl never vanishes."""
    s = np.sign(cl)
    idx = np.nonzero((s[:-1] <= 0) & (s[1:] > 0))[0]
    if len(idx):
        roots = alpha[idx] - cl[idx] * (alpha[idx + 1] - alpha[idx]) / (cl[idx + 1] - cl[idx])
        return float(roots[np.argmin(np.abs(roots))])
    k = int(np.argmin(np.abs(cl)))
    return float(alpha[k] - cl[k] / slope[k]) if slope[k] > 0 else float("nan")


def polar_from_arrays(re, alpha_deg, cl, cd, cm, source: str = "<arrays>") -> Polar:
    """Build a :class:`Polar` from flat columns (one row per (Re, alpha) point).

    Rows may come in any order. If the Reynolds numbers do not share one angle
    grid, every Reynolds row is resampled (linearly) on the union of the
    angles within the range common to all rows.
    """
    re = np.asarray(re, dtype=float)
    ad = np.asarray(alpha_deg, dtype=float)
    cl, cd, cm = (np.asarray(x, dtype=float) for x in (cl, cd, cm))
    res = np.unique(re)
    rows = []
    for r in res:
        m = re == r
        order = np.argsort(ad[m])
        a_r = ad[m][order]
        if np.any(np.diff(a_r) == 0):
            raise ConfigError(source, "alpha_deg", f"distinct angles for each Reynolds number (Re = {r:g} repeats one)",
                              float(a_r[np.nonzero(np.diff(a_r) == 0)[0][0]]))
        rows.append((a_r, cl[m][order], cd[m][order], cm[m][order]))
    grids = [r[0] for r in rows]
    if all(len(g) == len(grids[0]) and np.allclose(g, grids[0]) for g in grids):
        grid = grids[0]
        tabs = [np.vstack([r[k] for r in rows]) for k in (1, 2, 3)]
    else:
        lo = max(g[0] for g in grids)
        hi = min(g[-1] for g in grids)
        if not hi > lo:
            raise ConfigError(source, "alpha_deg", "angle ranges that overlap across the Reynolds numbers",
                              f"{[(float(g[0]), float(g[-1])) for g in grids]}")
        grid = np.unique(np.concatenate(grids))
        grid = grid[(grid >= lo) & (grid <= hi)]
        tabs = [np.vstack([np.interp(grid, r[0], r[k]) for r in rows]) for k in (1, 2, 3)]
    if len(grid) < 2:
        raise ConfigError(source, "alpha_deg", "at least 2 angles of attack per Reynolds number", len(grid))
    return Polar.from_tables(res, np.radians(grid), *tabs, source=source)


_REQUIRED = ("re", "alpha_deg", "cl", "cd", "cm")


def load_polar(path: str | Path) -> Polar:
    """Read a polar CSV: ``#`` comment lines, then a header with the columns
    ``re, alpha_deg, cl, cd, cm`` (any order, extra columns ignored).

    Raises
    ------
    ConfigError
        naming the file, the line and the column of the first bad value.
    """
    tab = read_numeric_table(path, _REQUIRED, what="polar CSV file", checks={
        "re": (lambda v: v > 0, "a positive Reynolds number"), "cd": (lambda v: v >= 0, "a drag coefficient >= 0")})
    src, data = tab.source, tab.columns
    if len(data["re"]) < 2:
        raise ConfigError(src, "<rows>", "at least 2 data rows", len(data["re"]))
    return polar_from_arrays(*(data[c] for c in _REQUIRED), source=src)
