"""Model-informed flutter extrapolation: the measured decay rates on the prediction's own curve.

The prediction model gives the critical (backward) whirl mode's decay rate ``s(V)`` over tunnel
speed; it bends the way the physics bends it (the aerodynamic damping of the backward mode falls
faster as V rises). The rig differs from the model - the pylon's stiffness and damping are not
known to better than 10 % and 50 % - but for this rig those differences act on the curve, to a
very good approximation, as a shift and a scale:

    sigma(V) = a + b s(V)

(a structural-damping change shifts the curve; a stiffness change scales its aerodynamic part; on
the twin's truth models with stiffness 0.9-1.1 and damping 0.6-1.5 times nominal the two-parameter
family reproduces the true V_crit within 0.05 m/s from noise-free steps at 7 m/s up to 0.3 m/s
below it, where a straight line in V misses by up to 1.0 m/s).

Steps of :func:`model_informed_fit`
-----------------------------------
1. The measured decay rates ``sigma_i`` with their covariance ``C`` (each step's std on the
   diagonal, from the damping and frequency std by the delta method; a full covariance when the
   caller has one: steps identified from overlapping data, or a common bias). A step whose
   frequency leaves the model's frequency curve by more than 4 std (:func:`frequency_outliers`:
   the identification took another pole there, typically the turbulence response of a weakly
   tapped mode) is left out, and the note says so.
2. Generalised least squares for ``theta = (a, b)``: ``X = [1, s(V_i)]``,
   ``theta = (X^T C^-1 X)^-1 X^T C^-1 sigma``, ``Cov(theta) = (X^T C^-1 X)^-1``; when the points
   scatter about the fit more than their std say (reduced chi-square above 1, a model-form error),
   the covariance is scaled by it and the interval uses Student's t with ``n - 2`` degrees of
   freedom.
3. ``V_crit``: the upward zero crossing of ``a + b s(V)`` on the prediction's speed grid (a
   prediction that stops short of the crossing is continued along its last slope, and the note
   says so).
4. Interval: the speeds at which "the decay rate is zero" is not rejected at the level
   ``1 - confidence``: ``|a + b s(V)| <= z sqrt(x(V)^T Cov(theta) x(V))``, ``x(V) = (1, s(V))``
   (Fieller's interval for the root of a linear model; exact for Gaussian errors, and unbounded
   above when the data do not exclude a curve that never crosses), widened at both ends by the
   family's own shape error, ``SHAPE_ERROR_M_S`` = 0.05 m/s (the largest miss on the twin's truth
   models from noise-free steps: a systematic error, so added, not combined in quadrature).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy import stats as _stats

__all__ = ["ModelCurve", "ModelInformedFit", "model_informed_fit", "frequency_outliers", "curve_of",
           "decay_rate_and_std"]


@dataclass(frozen=True, eq=False)
class ModelCurve:
    """A predicted mode over tunnel speed (on a grid): speeds [m/s], frequency [Hz], damping ratio [-]."""

    v_m_s: np.ndarray
    frequency_hz: np.ndarray
    damping_ratio: np.ndarray
    frequency_std_hz: np.ndarray | None = None       # the prediction's own std (an updated model), or None
    damping_std: np.ndarray | None = None

    def __post_init__(self):
        v = np.asarray(self.v_m_s, float)
        if v.ndim != 1 or v.size < 3 or np.any(np.diff(v) <= 0):
            raise ValueError("a model curve needs at least 3 strictly increasing speeds")
        for name in ("frequency_hz", "damping_ratio"):
            a = np.asarray(getattr(self, name), float)
            if a.shape != v.shape or not np.all(np.isfinite(a)):
                raise ValueError(f"model curve {name} must be finite, one value per speed")

    @property
    def decay_rate_1_s(self) -> np.ndarray:
        z = np.clip(np.asarray(self.damping_ratio, float), -0.99, 0.99)
        return -z * 2 * np.pi * np.asarray(self.frequency_hz, float) / np.sqrt(1 - z * z)

    def decay_rate_at(self, v) -> np.ndarray:
        """The curve at ``v``, continued beyond its ends along the slope of its last metre per second
        (a prediction computed over the plan's range only; the fit's note says when it was used)."""
        vv = np.asarray(self.v_m_s, float)
        s = self.decay_rate_1_s
        out = np.interp(v, vv, s)
        v = np.asarray(v, float)
        for end, sign in ((-1, 1.0), (0, -1.0)):
            ref = vv[end]
            k = np.flatnonzero(np.abs(vv - ref) <= 1.0)
            kk = k[np.argsort(vv[k])]
            slope = (s[kk[-1]] - s[kk[0]]) / (vv[kk[-1]] - vv[kk[0]]) if kk.size > 1 else 0.0
            beyond = (v - ref) * sign > 0
            out = np.where(beyond, s[end] + slope * (v - ref), out)
        return out

    def frequency_at(self, v) -> np.ndarray:
        return np.interp(v, self.v_m_s, self.frequency_hz)

    def damping_at(self, v) -> np.ndarray:
        return np.interp(v, self.v_m_s, self.damping_ratio)

    def frequency_std_at(self, v) -> float | None:
        return None if self.frequency_std_hz is None else float(np.interp(v, self.v_m_s, self.frequency_std_hz))

    def damping_std_at(self, v) -> float | None:
        return None if self.damping_std is None else float(np.interp(v, self.v_m_s, self.damping_std))


def curve_of(obj) -> ModelCurve:
    """A :class:`ModelCurve` from anything with ``v_m_s``, ``frequency_hz``, ``damping_ratio`` arrays
    (a tracked mode of :mod:`whirlrig.predictions`, a ``PredictedMode`` of the procedure, a dict)."""
    if isinstance(obj, ModelCurve):
        return obj
    get = (lambda k: obj[k]) if isinstance(obj, dict) else (lambda k: getattr(obj, k))

    def std(k):
        a = obj.get(k) if isinstance(obj, dict) else getattr(obj, k, None)
        return None if a is None else np.asarray(a, float)

    return ModelCurve(np.asarray(get("v_m_s"), float), np.asarray(get("frequency_hz"), float),
                      np.asarray(get("damping_ratio"), float), std("frequency_std_hz"), std("damping_std"))


def decay_rate_and_std(f_hz: float, zeta: float, f_std: float, z_std: float) -> tuple[float, float]:
    """``sigma = -zeta omega / sqrt(1 - zeta^2)`` [1/s] and its std by the delta method."""
    w = 2 * math.pi * f_hz
    s = -zeta * w / math.sqrt(1 - zeta * zeta)
    ds_dz = -w / (1 - zeta * zeta) ** 1.5
    ds_df = -2 * math.pi * zeta / math.sqrt(1 - zeta * zeta)
    fs = f_std if (f_std is not None and math.isfinite(f_std)) else 0.0
    return s, math.hypot(ds_dz * z_std, ds_df * fs)


@dataclass(frozen=True)
class ModelInformedFit:
    """Result of :func:`model_informed_fit`.

    Attributes
    ----------
    v_crit_m_s : float or None
    interval_m_s : (float, float)
        ``inf`` upper end: the data do not exclude "no crossing".
    shift_1_s, scale : float
        ``a`` and ``b``.
    covariance : ndarray (2, 2)
    reduced_chi2 : float
    residuals_sigma : tuple
        ``(sigma_i - fit) / std_i`` of the steps.
    note : str
    """

    v_crit_m_s: float | None
    interval_m_s: tuple
    shift_1_s: float
    scale: float
    covariance: np.ndarray
    reduced_chi2: float
    residuals_sigma: tuple
    note: str = ""


def _crossing(v, y) -> float | None:
    """The first upward zero crossing of ``y(v)`` on the grid (linear between nodes)."""
    up = np.flatnonzero((y[:-1] < 0) & (y[1:] >= 0))
    if up.size == 0:
        return None
    i = int(up[0])
    return float(v[i] - y[i] * (v[i + 1] - v[i]) / (y[i + 1] - y[i]))


def _accepted_interval(v, y, s_y, zq, v_hat) -> tuple[float, float]:
    """The connected set of grid speeds where ``|y| <= zq s_y``, around ``v_hat`` (step 4)."""
    ok = np.abs(y) <= zq * s_y
    if v_hat is None:
        idx = np.flatnonzero(ok)
        return (float(v[idx[0]]) if idx.size else math.inf, math.inf)
    i0 = int(np.clip(np.searchsorted(v, v_hat), 0, v.size - 1))
    if not ok[i0] and i0 > 0 and ok[i0 - 1]:
        i0 -= 1
    lo = hi = i0
    while lo > 0 and ok[lo - 1]:
        lo -= 1
    while hi < v.size - 1 and ok[hi + 1]:
        hi += 1
    lo_v = float(v[lo]) if lo > 0 else float(v[0])
    hi_v = float(v[hi]) if hi < v.size - 1 else math.inf
    return (min(lo_v, v_hat), max(hi_v, v_hat))


def frequency_outliers(v_steps, f_hz, f_std_hz, curve: ModelCurve, *, n_sigma: float = 4.0,
                       floor_rel: float = 0.003) -> np.ndarray:
    """Steps whose measured frequency leaves the model's frequency curve (scaled by one fitted
    factor) by more than ``n_sigma`` std (each step's std floored at ``floor_rel`` of the
    frequency, for the model's own shape error): the identification took another pole than the
    mode's there, and its damping is not the mode's either. Returns a boolean mask of the outliers
    (never more than a third of the steps, the worst first)."""
    v = np.asarray(v_steps, float)
    f = np.asarray(f_hz, float)
    sd = np.maximum(np.where(np.isfinite(f_std_hz), f_std_hz, 0.0), floor_rel * f)
    g = curve.frequency_at(v)
    out = np.zeros(v.size, bool)
    for _ in range(max(0, v.size // 3)):
        ok = ~out
        w = 1.0 / sd[ok] ** 2
        scale = float(np.sum(w * f[ok] * g[ok]) / np.sum(w * g[ok] ** 2))
        r = np.abs(f - scale * g) / sd
        r[out] = -1.0
        i = int(np.argmax(r))
        if r[i] <= n_sigma:
            break
        out[i] = True
    return out


#: the two-parameter family's own shape error in V_crit [m/s]: the largest miss on the twin's truth
#: models (stiffness 0.9-1.1, damping 0.6-1.5) from noise-free steps, tests/analysis/test_model_informed.py
SHAPE_ERROR_M_S = 0.05


def model_informed_fit(v_steps: Sequence[float], sigma: Sequence[float], covariance, curve: ModelCurve, *,
                       confidence: float = 0.9, v_max_m_s: float | None = None,
                       shape_error_m_s: float = SHAPE_ERROR_M_S) -> ModelInformedFit:
    """Fit ``sigma(V) = a + b s(V)`` to the measured decay rates and extrapolate (module docstring).

    Parameters
    ----------
    v_steps : sequence of float
        Tunnel speeds of the steps [m/s].
    sigma : sequence of float
        Measured decay rates of the critical mode [1/s].
    covariance : ndarray (n, n) or sequence of float (n,)
        Their covariance, or their std.
    curve : ModelCurve
        The prediction of the same mode.
    confidence : float
    v_max_m_s : float, optional
        Search the crossing up to here (default: the curve's last speed).
    """
    v = np.asarray(v_steps, float)
    y = np.asarray(sigma, float)
    n = v.size
    C = np.asarray(covariance, float)
    C = np.diag(C**2) if C.ndim == 1 else C
    if n < 2 or C.shape != (n, n):
        raise ValueError(f"need >= 2 steps with a decay rate and an ({n}, {n}) covariance, got {C.shape}")
    if not np.all(np.isfinite(C)) or np.any(np.diag(C) <= 0):
        raise ValueError("the decay rates' covariance must be finite with positive variances")
    X = np.column_stack([np.ones(n), curve.decay_rate_at(v)])
    Ci = np.linalg.inv(C)
    A = X.T @ Ci @ X
    cov = np.linalg.pinv(A)
    theta = cov @ X.T @ Ci @ y
    r = y - X @ theta
    dof = n - 2
    chi2 = float(r @ Ci @ r / dof) if dof > 0 else math.nan
    note = ""
    p = 0.5 + confidence / 2
    zq = float(_stats.norm.ppf(p))
    if dof > 0 and chi2 > 1.0:
        cov = cov * chi2
        zq = float(_stats.t.ppf(p, dof))
        note = f"covariance scaled by the reduced chi-square {chi2:.2f} (t with {dof} dof)"
    grid_hi = float(v_max_m_s) if v_max_m_s is not None else max(float(curve.v_m_s[-1]), 1.5 * float(v.max()))
    vg = np.linspace(float(min(curve.v_m_s[0], v.min())), grid_hi, 2001)
    xg = np.column_stack([np.ones(vg.size), curve.decay_rate_at(vg)])
    yg = xg @ theta
    sg = np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", xg, cov, xg), 0.0))
    above = vg >= v.min()
    v_hat = _crossing(vg[above], yg[above])
    lo, hi = _accepted_interval(vg[above], yg[above], sg[above], zq, v_hat)
    interval = (lo - shape_error_m_s, hi + shape_error_m_s)      # a bound on a systematic error: added
    if v_hat is not None and v_hat > float(curve.v_m_s[-1]):
        note = (note + "; " if note else "") + (f"crossing beyond the prediction's range (to "
                                                 f"{float(curve.v_m_s[-1]):.1f} m/s): curve continued linearly")
    sd = np.sqrt(np.diag(C))
    return ModelInformedFit(v_hat, interval, float(theta[0]), float(theta[1]), cov, chi2,
                            tuple(float(x) for x in r / sd), note)
