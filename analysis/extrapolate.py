"""Flutter-speed extrapolation from subcritical tunnel steps.

After each tunnel-speed step the procedure has the identified backward and
forward whirl modes (frequency, damping ratio and their std). Three
extrapolations predict where the backward mode will cross the stability
boundary:

(c) Model-informed (the answer when the prediction is given): the measured
    decay rates fitted with the prediction model's own curve of the backward
    mode, shifted and scaled, ``sigma(V) = a + b s(V)``, by generalised least
    squares with every step's std (and correlation), the interval by test
    inversion (Fieller): :mod:`whirlrig.analysis.model_informed`. It bends the
    way the physics does; a straight line in V does not (on the twin's truth
    models it overshot by up to 1.0 m/s).

(a) Decay-rate trend. The backward mode's decay rate ``sigma = Re(lambda) =
    -zeta omega_d / sqrt(1 - zeta^2)`` (thesis eq. 3.128, 3.137) is fitted
    against the tunnel speed ``V`` by weighted least squares (weights
    ``1 / std(sigma)^2``, degree 1 by default); ``V_crit`` is the root where the
    fit crosses zero upwards. Without a prediction this is what is left.

(b) Zimmerman-Weissenburger flutter margin, the independent check: for the two
    whirl modes with poles ``lambda_1``, ``lambda_2`` the quartic with roots
    ``lambda_1, conj(lambda_1), lambda_2, conj(lambda_2)``,
    ``p^4 + A3 p^3 + A2 p^2 + A1 p + A0``, is Routh-Hurwitz stable while

        F = A2 (A1 / A3) - (A1 / A3)^2 - A0  > 0

    (``F = 0`` exactly when one of the modes has zero real part). For
    quasi-steady aerodynamics ``F`` is close to a quadratic in dynamic
    pressure ``q = rho V^2 / 2``; the weighted quadratic fit's root gives
    ``q_crit`` and ``V_crit = sqrt(2 q_crit / rho)``. It uses both modes and no
    model: ``margin_agrees`` says whether its interval overlaps the
    model-informed one; when it does not, the reported interval is the union
    of the two (the model's shape or an identification is in question).

Intervals of (a) and (b) come from a parametric bootstrap (deterministic
seed): every step's frequencies and damping ratios are redrawn from normal
distributions with their std - inflated by ``sqrt(reduced chi^2)`` when the
points scatter more about the fit than their std say - the fit and root are
recomputed, and the interval is the central ``confidence`` percentile range of
the roots (a bootstrap sample without a crossing counts as +inf). Without a
prediction the answer ("combined") is the inverse-variance mean of (a) and
(b), with an interval whose half-width is that of the better estimate widened
by half the disagreement between them.

References
----------
Zimmerman, N. H. and Weissenburger, J. T. (1964). Prediction of flutter
onset speed based on flight testing at subcritical speeds. J. Aircraft 1(4),
190-202.
Price, S. J. and Lee, B. H. K. (1993). Evaluation and extension of the
flutter-margin method for flight flutter prediction. J. Aircraft 30(3),
395-402.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from .model_informed import curve_of, decay_rate_and_std, frequency_outliers, model_informed_fit

__all__ = [
    "StepModes",
    "TrendFit",
    "FlutterExtrapolation",
    "flutter_margin",
    "extrapolate_flutter",
]

AIR_DENSITY_KG_M3 = 1.225  # Table 4.1 of the thesis


def _get(m, name, default=None):
    if m is None:
        return default
    if isinstance(m, Mapping):
        return m.get(name, default)
    return getattr(m, name, default)


def _mode_values(m) -> tuple[float, float, float, float]:
    f = float(_get(m, "frequency_hz"))
    z = float(_get(m, "damping_ratio"))
    fs = _get(m, "frequency_std_hz", float("nan"))
    zs = _get(m, "damping_ratio_std", float("nan"))
    fs = float("nan") if fs is None else float(fs)
    zs = float("nan") if zs is None else float(zs)
    if not (math.isfinite(f) and f > 0):
        raise ValueError(f"mode frequency_hz must be a positive number, got {f!r}")
    if not (math.isfinite(z) and -1 < z < 1):
        raise ValueError(f"mode damping_ratio must be in (-1, 1), got {z!r}")
    return f, z, fs, zs


def _pole(f_hz: float, zeta: float) -> complex:
    wd = 2 * math.pi * f_hz
    return complex(-zeta * wd / math.sqrt(1 - zeta * zeta), wd)


@dataclass(frozen=True)
class StepModes:
    """The whirl modes identified at one tunnel step.

    Attributes
    ----------
    speed_m_s : float
        Measured tunnel speed [m/s].
    rpm : float
        Measured rotor speed [rpm].
    backward, forward : mode-like or None
        Objects (or mappings) with ``frequency_hz``, ``damping_ratio`` and
        optionally ``frequency_std_hz``, ``damping_ratio_std`` - e.g.
        :class:`whirlrig.analysis.identify.Mode`.
    air_density_kg_m3 : float, optional
        Air density at this step (default: the call's ``air_density_kg_m3``).
    """

    speed_m_s: float
    rpm: float
    backward: object = None
    forward: object = None
    air_density_kg_m3: float | None = None

    @classmethod
    def from_modes(cls, speed_m_s: float, rpm: float, modes: Sequence[object],
                   air_density_kg_m3: float | None = None) -> "StepModes":
        """Pick the backward and forward mode from a list by their ``whirl`` tag.

        Without tags (``"unknown"``) the lowest-frequency mode is taken as the
        backward one and the next as the forward one (thesis Section 2.1:
        the backward mode has the lower frequency).
        """
        modes = list(modes)
        bw = [m for m in modes if _get(m, "whirl") == "backward"]
        fw = [m for m in modes if _get(m, "whirl") == "forward"]
        rest = sorted((m for m in modes if _get(m, "whirl") not in ("backward", "forward")),
                      key=lambda m: _get(m, "frequency_hz"))
        b = min(bw, key=lambda m: _get(m, "frequency_hz")) if bw else (rest.pop(0) if rest else None)
        f = min(fw, key=lambda m: _get(m, "frequency_hz")) if fw else (rest.pop(0) if rest else None)
        return cls(float(speed_m_s), float(rpm), b, f, air_density_kg_m3)


@dataclass(frozen=True)
class TrendFit:
    """One extrapolation.

    Attributes
    ----------
    method : {"model_informed", "decay_rate", "zimmerman_weissenburger"}
    v_crit_m_s : float or None
        Predicted flutter speed [m/s]; None if the trend does not cross.
    interval_m_s : (float, float)
        Bootstrap interval [m/s] (``inf`` upper bound when some bootstrap
        samples do not cross).
    variable : {"speed_m_s", "dynamic_pressure_Pa", "predicted_decay_rate_1_s"}
        Abscissa of the fit.
    coefficients : tuple of float
        Polynomial coefficients, highest power first (numpy.polyval order).
    x, y, y_std : tuple of float
        The points fitted (sigma in 1/s, or F in rad^4/s^4).
    reduced_chi2 : float
        ``sum(r^2 / std^2) / dof`` (nan without dof).
    note : str
        What limited the fit, if anything.
    """

    method: str
    v_crit_m_s: float | None
    interval_m_s: tuple
    variable: str
    coefficients: tuple
    x: tuple
    y: tuple
    y_std: tuple
    reduced_chi2: float
    note: str = ""

    @property
    def half_width_m_s(self) -> float:
        lo, hi = self.interval_m_s
        return 0.5 * (hi - lo)


@dataclass(frozen=True)
class FlutterExtrapolation:
    """Result of :func:`extrapolate_flutter`.

    Attributes
    ----------
    v_crit_m_s : float or None
        Extrapolated flutter speed [m/s] (None: no crossing predicted).
    interval_m_s : (float, float)
        Confidence interval [m/s].
    method : str
        ``"model_informed"``, ``"combined"``, ``"decay_rate"``,
        ``"zimmerman_weissenburger"`` or ``"none"``.
    confidence : float
        Level of the interval.
    decay_rate, flutter_margin, model_informed : TrendFit or None
        The extrapolations (the model-informed one only with a prediction).
    message : str
        Human-readable summary.
    margin_agrees : bool or None
        The model-informed and the Zimmerman-Weissenburger intervals overlap (None: one of them
        has no crossing; False also when the model's curve has none in range but the
        Zimmerman-Weissenburger trend crosses below what the curve excludes).
    """

    v_crit_m_s: float | None
    interval_m_s: tuple
    method: str
    confidence: float
    decay_rate: TrendFit | None = None
    flutter_margin: TrendFit | None = None
    message: str = ""
    model_informed: TrendFit | None = None
    margin_agrees: bool | None = None

    def to_dict(self) -> dict:
        def fit(t):
            if t is None:
                return None
            return {"v_crit_m_s": t.v_crit_m_s, "interval_m_s": [_j(x) for x in t.interval_m_s],
                    "variable": t.variable, "coefficients": list(t.coefficients), "note": t.note}

        return {"v_crit_m_s": self.v_crit_m_s, "interval_m_s": [_j(x) for x in self.interval_m_s],
                "method": self.method, "confidence": self.confidence,
                "decay_rate": fit(self.decay_rate), "flutter_margin": fit(self.flutter_margin),
                "model_informed": fit(self.model_informed), "margin_agrees": self.margin_agrees,
                "message": self.message}


def _j(x):
    return None if x is None or not math.isfinite(x) else float(x)


# ------------------------------------------------------------------------------------------------
# Zimmerman-Weissenburger


def flutter_margin(lambda_1: complex, lambda_2: complex) -> float:
    """Zimmerman-Weissenburger flutter margin ``F = A2 (A1/A3) - (A1/A3)^2 - A0`` [rad^4/s^4].

    ``A3 .. A0`` are the coefficients of
    ``(p - l1)(p - conj l1)(p - l2)(p - conj l2) = p^4 + A3 p^3 + A2 p^2 + A1 p + A0``.
    Positive when both modes are stable (decaying), zero when one is on the
    boundary.

    Examples
    --------
    >>> flutter_margin(complex(-0.2, 12.0), complex(-0.4, 23.0)) > 0
    True
    >>> abs(flutter_margin(complex(0.0, 12.0), complex(-0.4, 23.0))) < 1e-6
    True
    """
    s1, w1 = lambda_1.real, lambda_1.imag
    s2, w2 = lambda_2.real, lambda_2.imag
    # (p^2 + a1 p + b1)(p^2 + a2 p + b2) with a = -2 sigma, b = |lambda|^2
    a1, b1 = -2 * s1, s1 * s1 + w1 * w1
    a2, b2 = -2 * s2, s2 * s2 + w2 * w2
    A3 = a1 + a2
    A2 = b1 + b2 + a1 * a2
    A1 = a1 * b2 + a2 * b1
    A0 = b1 * b2
    if A3 == 0:
        return float("nan")
    r = A1 / A3
    return float(A2 * r - r * r - A0)


# ------------------------------------------------------------------------------------------------
# fitting helpers


def _wpolyfit(x, y, s, deg):
    w = 1.0 / s
    V = np.vander(x, deg + 1)
    coef, *_ = np.linalg.lstsq(V * w[:, None], y * w, rcond=None)
    return coef


def _scatter_std(x, y, deg):
    """Equal std for points without one: the rms residual about an unweighted fit (dof-corrected),
    floored at 1e-6 of the data's scale; 5 % of the scale when the fit has no dof."""
    scale = max(float(np.max(np.abs(y))), 1e-300)
    dof = x.size - (deg + 1)
    if dof <= 0:
        return np.full(y.size, 0.05 * scale)
    c = np.polyfit(x, y, deg)
    r = y - np.polyval(c, x)
    return np.full(y.size, max(math.sqrt(float(r @ r) / dof), 1e-6 * scale))


def _quadratic_term(x, y, s):
    """Weighted quadratic fit: the x^2 coefficient and its std (scaled by the reduced chi^2 when > 1)."""
    w = 1.0 / s
    V = np.vander(x, 3) * w[:, None]
    coef, *_ = np.linalg.lstsq(V, y * w, rcond=None)
    cov = np.linalg.pinv(V.T @ V)
    dof = x.size - 3
    r = (y - np.polyval(coef, x)) * w
    chi2 = float(r @ r / dof) if dof > 0 else 1.0
    return float(coef[0]), float(math.sqrt(cov[0, 0] * max(chi2, 1.0)))


def _upward_root(coef, x_lo, x_hi):
    """Smallest real root in [x_lo, x_hi] where the polynomial crosses zero upwards."""
    roots = np.roots(coef) if len(coef) > 1 else np.array([])
    d = np.polyder(coef) if len(coef) > 1 else np.array([0.0])
    best = None
    for r in roots:
        if abs(r.imag) > 1e-9 * max(1.0, abs(r.real)):
            continue
        x = r.real
        if x_lo <= x <= x_hi and np.polyval(d, x) > 0:
            best = x if best is None else min(best, x)
    return best


def _fit_and_bootstrap(x, y_fn, draw_fn, deg, x_lo, x_hi, n_boot, rng, sign, to_v):
    """Fit ``sign * y`` (so that the crossing is upward) against x, root, bootstrap."""
    y, s = y_fn()
    yy = sign * y
    coef = _wpolyfit(x, yy, s, deg)
    dof = x.size - (deg + 1)
    r = yy - np.polyval(coef, x)
    chi2 = float(np.sum((r / s) ** 2) / dof) if dof > 0 else float("nan")
    infl = math.sqrt(chi2) if (math.isfinite(chi2) and chi2 > 1) else 1.0
    root = _upward_root(coef, x_lo, x_hi)
    roots = []
    for _ in range(n_boot):
        yb = sign * draw_fn(rng, infl)
        cb = _wpolyfit(x, yb, s, deg)
        rb = _upward_root(cb, x_lo, x_hi)
        roots.append(math.inf if rb is None else to_v(rb))
    return coef, chi2, (None if root is None else to_v(root)), np.array(roots)


def _interval(roots, confidence):
    """Central ``confidence`` range of the bootstrap roots (order statistics; +inf = no crossing)."""
    r = np.sort(np.asarray(roots, float))
    n = r.size
    a = (1 - confidence) / 2
    lo = float(r[min(n - 1, int(math.floor(a * n)))])
    hi = float(r[min(n - 1, max(0, int(math.ceil((1 - a) * n)) - 1))])
    return (lo, hi)


# ------------------------------------------------------------------------------------------------
# the extrapolation


def _decay_rate_trend(steps, degree, v_hi, n_bootstrap, rng, confidence) -> TrendFit | None:
    """(a) The backward mode's decay rate against V, polynomial of ``degree``, bootstrap interval."""
    pts = [(st.speed_m_s, _mode_values(st.backward)) for st in steps if st.backward is not None]
    if len(pts) < 2:
        return None
    x = np.array([p[0] for p in pts])
    f, z, fs_, zs_ = np.array([p[1] for p in pts]).T
    deg = degree if len(pts) >= degree + 2 else 1
    note = "" if deg == degree else f"degree lowered to {deg} (only {len(pts)} steps)"
    fs_ = np.where(np.isfinite(fs_) & (fs_ > 0), fs_, 0.0)
    have_std = np.isfinite(zs_) & (zs_ > 0)
    if not have_std.all():
        note = (note + "; " if note else "") + "some damping std missing: unit weights, scatter-based interval"
    zs_ = np.where(have_std, zs_, 0.0)

    def sigma_of(fv, zv):
        zv = np.clip(zv, -0.99, 0.99)
        return -zv * 2 * np.pi * fv / np.sqrt(1 - zv * zv)

    def y_fn():
        y = sigma_of(f, z)
        w = 2 * np.pi * f
        ds_dz = -w / (1 - z * z) ** 1.5
        ds_df = -2 * np.pi * z / np.sqrt(1 - z * z)
        s = np.sqrt((ds_dz * zs_) ** 2 + (ds_df * fs_) ** 2)
        if not have_std.all():
            s = _scatter_std(x, y, deg)
        return y, s

    y0, s0 = y_fn()

    def draw(rng_, infl):
        if have_std.all():
            return sigma_of(f + infl * fs_ * rng_.standard_normal(f.size), z + infl * zs_ * rng_.standard_normal(z.size))
        return y0 + infl * s0 * rng_.standard_normal(y0.size)

    coef, chi2, v_c, roots = _fit_and_bootstrap(x, y_fn, draw, deg, 0.0, v_hi, n_bootstrap, rng, 1.0, lambda r: float(r))
    return TrendFit("decay_rate", v_c, _interval(roots, confidence), "speed_m_s", tuple(float(c) for c in coef),
                    tuple(float(v) for v in x), tuple(float(v) for v in y0), tuple(float(v) for v in s0), chi2, note)


def _margin_trend(steps, rho_default, margin_degree, v_hi, n_bootstrap, rng, confidence) -> TrendFit | None:
    """(b) The Zimmerman-Weissenburger margin of the two modes against q, bootstrap interval."""
    pts = [(st, _mode_values(st.backward), _mode_values(st.forward)) for st in steps
           if st.backward is not None and st.forward is not None]
    if len(pts) < 2:
        return None
    rho = np.array([st.air_density_kg_m3 or rho_default for st, _, _ in pts], float)
    v = np.array([st.speed_m_s for st, _, _ in pts])
    q = 0.5 * rho * v * v
    rho_ref = float(np.mean(rho))
    mb = np.array([p[1] for p in pts])
    mf = np.array([p[2] for p in pts])

    def F_of(b, fw):
        return np.array([flutter_margin(_pole(b[i, 0], b[i, 1]), _pole(fw[i, 0], fw[i, 1])) for i in range(b.shape[0])])

    def stds(arr):
        a = arr.copy()
        for j in (2, 3):
            a[:, j] = np.where(np.isfinite(a[:, j]) & (a[:, j] > 0), a[:, j], 0.0)
        return a

    mbs, mfs = stds(mb), stds(mf)
    have = bool(np.all(mbs[:, 3] > 0) and np.all(mfs[:, 3] > 0))
    F0 = F_of(mb, mf)

    def y_fn():
        # std of F by finite differences over the four inputs of each step
        s = np.zeros(F0.size)
        for arr, col in ((mb, 0), (mb, 1), (mf, 0), (mf, 1)):
            sd = (mbs if arr is mb else mfs)[:, col + 2]
            h = np.where(sd > 0, sd, 1e-6 * np.maximum(np.abs(arr[:, col]), 1e-3))
            b2, f2 = mb.copy(), mf.copy()
            (b2 if arr is mb else f2)[:, col] += h
            s += ((F_of(b2, f2) - F0) / h * sd) ** 2
        s = np.sqrt(s)
        if not have or not np.all(s > 0):
            s = _scatter_std(q, F0, 2 if q.size >= 4 else 1)
        return F0, s

    def draw(rng_, infl):
        b2, f2 = mb.copy(), mf.copy()
        if have:
            for arr, sarr in ((b2, mbs), (f2, mfs)):
                arr[:, 0] += infl * sarr[:, 2] * rng_.standard_normal(arr.shape[0])
                arr[:, 1] = np.clip(arr[:, 1] + infl * sarr[:, 3] * rng_.standard_normal(arr.shape[0]), -0.99, 0.99)
            return F_of(b2, f2)
        _, s_ = y_fn()
        return F0 + infl * s_ * rng_.standard_normal(F0.size)

    # degree: "auto" keeps the quadratic term of Zimmerman-Weissenburger only where the data
    # resolve it (|c2| > 2 std with >= 4 steps); a poorly resolved curvature makes the quadratic
    # bend away from zero and predict no crossing at all.
    F_nom, s_nom = y_fn()
    if margin_degree == "auto":
        deg = 1
        if len(pts) >= 4:
            c2, c2_std = _quadratic_term(q, F_nom, s_nom)
            if abs(c2) > 2 * c2_std:
                deg = 2
        note = f"degree {deg} (auto)"
    else:
        deg = margin_degree if len(pts) >= margin_degree + 1 else 1
        note = "" if deg == margin_degree else f"degree lowered to {deg} (only {len(pts)} steps)"
    # F falls to zero: fit -F so that the crossing is upward
    coef, chi2, v_c, roots = _fit_and_bootstrap(q, y_fn, draw, deg, 0.0, 0.5 * rho_ref * v_hi * v_hi, n_bootstrap,
                                                 rng, -1.0, lambda r: math.sqrt(2 * max(r, 0.0) / rho_ref))
    return TrendFit("zimmerman_weissenburger", v_c, _interval(roots, confidence), "dynamic_pressure_Pa",
                    tuple(float(-c) for c in coef), tuple(float(x) for x in q), tuple(float(x) for x in F0),
                    tuple(float(x) for x in s_nom), chi2, note)


def _model_informed(steps, curve, covariance, confidence, v_hi) -> TrendFit | None:
    """(c) The backward mode's decay rates on the prediction's curve (:mod:`~whirlrig.analysis.model_informed`)."""
    pts = [(st.speed_m_s, _mode_values(st.backward)) for st in steps if st.backward is not None]
    if len(pts) < 2:
        return None
    v = np.array([p[0] for p in pts])
    sig, sd = np.array([decay_rate_and_std(f, z, fs_, zs_) for _v, (f, z, fs_, zs_) in pts]).T
    if not np.all(np.isfinite(sd) & (sd > 0)):
        return None
    cov = np.diag(sd**2)
    if covariance is not None:
        cov = np.asarray(covariance, float)
        if cov.shape != (v.size, v.size):
            raise ValueError(f"covariance must be ({v.size}, {v.size}) for the steps with a backward mode, "
                             f"got {cov.shape}")
    f_all = np.array([p[1][0] for p in pts])
    f_std = np.array([p[1][2] for p in pts])
    out = frequency_outliers(v, f_all, f_std, curve)
    if v.size - np.count_nonzero(out) < 2:
        out[:] = False
    keep = ~out
    fit = model_informed_fit(v[keep], sig[keep], cov[np.ix_(keep, keep)], curve, confidence=confidence,
                             v_max_m_s=v_hi)
    if np.any(out):
        dropped = ", ".join(f"{x:.2f}" for x in v[out])
        fit = dataclasses.replace(fit, note=(fit.note + "; " if fit.note else "") +
                                  f"left out (frequency off the model's curve by > 4 std): {dropped} m/s")
    v, sig, sd, cov = v[keep], sig[keep], sd[keep], cov[np.ix_(keep, keep)]
    x = curve.decay_rate_at(v)
    return TrendFit("model_informed", fit.v_crit_m_s, fit.interval_m_s, "predicted_decay_rate_1_s",
                    (fit.scale, fit.shift_1_s), tuple(float(a) for a in x), tuple(float(a) for a in sig),
                    tuple(float(a) for a in np.sqrt(np.diag(cov))), fit.reduced_chi2,
                    fit.note or f"sigma = {fit.shift_1_s:+.4f} 1/s + {fit.scale:.3f} x predicted")


def _agree(a: TrendFit | None, b: TrendFit | None) -> bool | None:
    """Do two extrapolations' intervals overlap (None when one has no crossing to compare)?"""
    if a is None or b is None or a.v_crit_m_s is None or b.v_crit_m_s is None:
        return None
    return bool(a.interval_m_s[0] <= b.interval_m_s[1] and b.interval_m_s[0] <= a.interval_m_s[1])


def _validated(steps, method, air_density_kg_m3, decay_rate_degree, margin_degree, confidence, n_bootstrap):
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")
    if not (isinstance(air_density_kg_m3, (int, float)) and air_density_kg_m3 > 0):
        raise ValueError(f"air_density_kg_m3 must be a positive number, got {air_density_kg_m3!r}")
    if decay_rate_degree not in (1, 2):
        raise ValueError(f"decay_rate_degree must be 1 or 2, got {decay_rate_degree!r}")
    if margin_degree not in (1, 2, "auto"):
        raise ValueError(f"margin_degree must be 1, 2 or 'auto', got {margin_degree!r}")
    if not (0 < confidence < 1):
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    if not (isinstance(n_bootstrap, int) and n_bootstrap >= 100):
        raise ValueError(f"n_bootstrap must be an integer >= 100, got {n_bootstrap!r}")
    steps = list(steps)
    for i, st in enumerate(steps):
        if not isinstance(st, StepModes):
            raise ValueError(f"steps[{i}] must be a StepModes, got {type(st).__name__}")
        if not (math.isfinite(st.speed_m_s) and st.speed_m_s >= 0):
            raise ValueError(f"steps[{i}].speed_m_s must be a non-negative number, got {st.speed_m_s!r}")
    return steps


METHODS = ("auto", "model_informed", "combined", "decay_rate", "zimmerman_weissenburger")


def extrapolate_flutter(
    steps: Sequence[StepModes],
    *,
    method: str = "auto",
    prediction=None,
    covariance=None,
    air_density_kg_m3: float = AIR_DENSITY_KG_M3,
    decay_rate_degree: int = 1,
    margin_degree: int | str = "auto",
    confidence: float = 0.9,
    n_bootstrap: int = 1000,
    seed: int = 0,
    v_max_m_s: float | None = None,
) -> FlutterExtrapolation:
    """Extrapolate the flutter speed from the steps so far (module docstring).

    Parameters
    ----------
    steps : sequence of StepModes
        One entry per tunnel step (any order).
    method : {"auto", "model_informed", "combined", "decay_rate", "zimmerman_weissenburger"}
        Which answer to return as ``v_crit_m_s``. ``"auto"``: the model-informed extrapolation
        when a prediction is given (the Zimmerman-Weissenburger margin as its independent check),
        else ``"combined"`` (decay-rate trend and margin).
    prediction : curve-like, optional
        The predicted critical (backward) mode over speed: an object or mapping with ``v_m_s``,
        ``frequency_hz`` and ``damping_ratio`` arrays (:class:`~whirlrig.analysis.model_informed.ModelCurve`).
    covariance : ndarray (n, n), optional
        Covariance of the backward decay rates [1/s^2] of the steps that have a backward mode, in
        their order (default: diagonal from each step's std).
    air_density_kg_m3 : float
        Air density for the dynamic pressure [kg/m^3] (steps may override).
    decay_rate_degree : int
        Degree of the decay-rate polynomial in V (1, or 2 with >= 4 steps).
    margin_degree : {"auto", 1, 2}
        Degree of the flutter-margin polynomial in q. ``"auto"``: the quadratic of Zimmerman and
        Weissenburger when at least 4 steps resolve its curvature (coefficient beyond 2 std).
    confidence : float
        Level of the interval, in (0, 1).
    n_bootstrap : int
        Bootstrap samples (>= 100) of the trend and margin fits.
    seed : int
        Bootstrap seed (the result is deterministic).
    v_max_m_s : float, optional
        Search crossings up to this speed [m/s] (default: the prediction's last speed or 1.5 times
        the fastest step, whichever is higher; three times the fastest step without a prediction).

    Returns
    -------
    FlutterExtrapolation
    """
    steps = _validated(steps, method, air_density_kg_m3, decay_rate_degree, margin_degree, confidence, n_bootstrap)
    if not steps:
        return FlutterExtrapolation(None, (math.inf, math.inf), "none", confidence, message="no steps yet")
    curve = curve_of(prediction) if prediction is not None else None
    if method == "model_informed" and curve is None:
        raise ValueError("method 'model_informed' needs the prediction of the critical mode (prediction=...)")
    v_all = np.array([st.speed_m_s for st in steps])
    v_hi = float(v_max_m_s) if v_max_m_s is not None else (
        max(float(curve.v_m_s[-1]), 1.5 * float(v_all.max())) if curve is not None else 3.0 * float(v_all.max()))
    rng_a, rng_b = (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(2))
    dr = _decay_rate_trend(steps, decay_rate_degree, v_hi, n_bootstrap, rng_a, confidence)
    zw = _margin_trend(steps, air_density_kg_m3, margin_degree, v_hi, n_bootstrap, rng_b, confidence)
    mi = _model_informed(steps, curve, covariance, confidence, v_hi) if curve is not None else None
    if method == "auto":
        method = "model_informed" if mi is not None else "combined"
    return _answer(method, dr, zw, mi, confidence, v_hi)


def _answer(method, dr, zw, mi, confidence, v_hi) -> FlutterExtrapolation:
    """The extrapolation the method asks for, with the others attached."""
    def usable(t):
        return t is not None and t.v_crit_m_s is not None

    if method == "model_informed":
        agree = _agree(mi, zw)
        if not usable(mi):
            # no speed up to v_hi is consistent with a crossing: the steps exclude V_crit below v_hi, not
            # everywhere ((inf, inf) said more than was searched)
            lo = min(mi.interval_m_s[0], v_hi) if mi is not None else math.inf
            msg = f"no crossing predicted up to {v_hi:.1f} m/s on the model's curve"
            if usable(zw) and zw.interval_m_s[0] < lo:
                # the independent check crosses below what the model's curve excludes: the curve's shape may be
                # what is wrong (e.g. the aerodynamics: README "When the aerodynamics are wrong"), so the lower end
                # holds both answers, as an interval does when the two disagree
                lo, agree = zw.interval_m_s[0], False
                msg += f" (Zimmerman-Weissenburger disagrees: {zw.v_crit_m_s:.2f} m/s; the lower end is its)"
            return FlutterExtrapolation(None, (lo, math.inf), "none", confidence, dr, zw, msg, mi, agree)
        interval = mi.interval_m_s
        if agree is False:       # the independent check disagrees: the interval holds both answers
            interval = (min(mi.interval_m_s[0], zw.interval_m_s[0]), max(mi.interval_m_s[1], zw.interval_m_s[1]))
        check = "" if agree is None else (" (Zimmerman-Weissenburger agrees)" if agree else
                                          f" (Zimmerman-Weissenburger disagrees: {zw.v_crit_m_s:.2f} m/s; "
                                          f"the interval covers both)")
        return FlutterExtrapolation(mi.v_crit_m_s, interval, "model_informed", confidence, dr, zw,
                                    f"V_crit {mi.v_crit_m_s:.2f} m/s from the model's curve{check}", mi, agree)
    if method == "decay_rate":
        chosen = [dr] if usable(dr) else []
    elif method == "zimmerman_weissenburger":
        chosen = [zw] if usable(zw) else []
    else:
        chosen = [t for t in (dr, zw) if usable(t)]
    if not chosen:
        if dr is None and zw is None:
            msg = "need at least two steps with an identified backward mode"
        else:
            msg = "no crossing predicted up to {:.1f} m/s: the trend stays stable".format(v_hi)
        # the interval lower bound still says how far the data exclude flutter
        lows = [min(t.interval_m_s[0], v_hi) for t in (dr, zw) if t is not None]   # searched up to v_hi only
        lo = min(lows) if lows else math.inf
        return FlutterExtrapolation(None, (lo, math.inf), "none", confidence, dr, zw, msg, mi)
    if len(chosen) == 1:
        t = chosen[0]
        return FlutterExtrapolation(t.v_crit_m_s, t.interval_m_s, t.method, confidence, dr, zw,
                                    f"V_crit {t.v_crit_m_s:.2f} m/s from the {t.method.replace('_', ' ')} trend", mi)
    z = 1.6448536269514722 if abs(confidence - 0.9) < 1e-12 else _norm_ppf(0.5 + confidence / 2)
    vs, ws, hs = [], [], []
    for t in chosen:
        h = t.half_width_m_s
        if not math.isfinite(h) or h <= 0:
            h = max(abs(t.v_crit_m_s) * 0.5, 1e-3)
        vs.append(t.v_crit_m_s)
        hs.append(h)
        ws.append((z / h) ** 2)
    v_c = float(np.dot(ws, vs) / np.sum(ws))
    h = math.sqrt(min(hs) ** 2 + (0.5 * (max(vs) - min(vs))) ** 2)
    msg = (f"V_crit {v_c:.2f} m/s (decay rate {dr.v_crit_m_s:.2f}, "
           f"Zimmerman-Weissenburger {zw.v_crit_m_s:.2f})")
    return FlutterExtrapolation(v_c, (v_c - h, v_c + h), "combined", confidence, dr, zw, msg, mi)


def _norm_ppf(p: float) -> float:
    from scipy.stats import norm

    return float(norm.ppf(p))
