"""Model calibration: fit pylon stiffness and damping to ground-test modes.

A ground test (tunnel off; rotor still, then a rotor-speed sweep at zero wind)
gives the pitch and yaw modes (rotor still) and the backward and forward
whirl modes (rotor spinning) of the real rig. :func:`calibrate_pylon` adjusts
the model parameters (typically ``K_theta``, ``K_psi``, ``C_theta``,
``C_psi``) so that the model's modes match them in the least-squares sense.

The model is a callback ``model_fn(params, rpm) -> modes`` so that this module
stays independent of the predictions package (and testable against any
model): the caller wraps the rig model, e.g.
``lambda p, rpm: predict_modes(rig.with_pylon(**p), v=0, rpm=rpm)``.

Residuals
---------
For every measured mode, paired with a predicted mode (by tag where both
carry one - ``backward``/``forward``, or ``pitch``/``yaw`` from the amplitude
ratio of a non-whirling mode, so that the rotor-still test tells ``K_theta``
from ``K_psi`` - else by an optimal assignment on frequency)::

    r_f = (f_model - f_meas) / max(std_f, frequency_floor_rel * f_meas)
    r_z = (zeta_model - zeta_meas) / max(std_zeta, damping_floor)

A measured mode without a model counterpart contributes a fixed penalty.
Positive parameters are fitted in log space (a stiffness cannot go negative
and the parameters differ by orders of magnitude); the std of each parameter
comes from the Jacobian at the solution, scaled by the reduced chi-square
when the fit is worse than the measurement std say.

References
----------
Friswell, M. I. and Mottershead, J. E. (1995). Finite Element Model Updating
in Structural Dynamics. Kluwer (sensitivity-based updating, Ch. 7).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Callable, Mapping, Sequence

import numpy as np
from scipy.optimize import least_squares, linear_sum_assignment

__all__ = ["GroundTestPoint", "CalibrationResult", "calibrate_pylon", "calibrate_extended", "EXTENSION_LEVEL", "DIFF_STEP"]

_PENALTY = 30.0


def _get(m, name, default=None):
    if isinstance(m, Mapping):
        return m.get(name, default)
    return getattr(m, name, default)


def _tag(m):
    """``backward``/``forward`` (whirl tag), or ``pitch``/``yaw`` for a mode that lives on one axis.

    A non-whirling mode (rotor still) is tagged by its amplitude ratio
    ``R = |psi| / (|theta| + |psi|)`` (eq. 3.142): below 0.2 pitch, above 0.8
    yaw; the tag may also be given as ``whirl`` or ``name``.
    """
    t = _get(m, "whirl") or _get(m, "name")
    if t in ("backward", "forward", "pitch", "yaw"):
        return t
    r = _get(m, "amplitude_ratio")
    if r is not None and math.isfinite(float(r)):
        if float(r) < 0.2:
            return "pitch"
        if float(r) > 0.8:
            return "yaw"
    return None


@dataclass(frozen=True)
class GroundTestPoint:
    """The modes identified at one rotor speed of the ground test.

    Attributes
    ----------
    rpm : float
        Rotor speed [rpm] (0: rotor still).
    modes : tuple of mode-like
        ``frequency_hz``, ``damping_ratio`` and optionally their std and a
        ``whirl`` tag (e.g. :class:`whirlrig.analysis.identify.Mode`).
    """

    rpm: float
    modes: tuple


@dataclass(frozen=True)
class CalibrationResult:
    """Result of :func:`calibrate_pylon`.

    Attributes
    ----------
    params : dict
        Fitted parameters (and the fixed ones), in the units of ``x0``.
    params_std : dict
        One-sigma std of the fitted parameters (0 for fixed ones).
    success : bool
        The optimiser converged.
    cost : float
        ``0.5 * sum(residual^2)``.
    reduced_chi2 : float
        ``sum(residual^2) / (n_residuals - n_fitted)`` (nan without dof).
    residuals : tuple of float
        Normalised residuals at the solution.
    predicted : tuple of tuple
        Model modes at each ground-test point at the solution.
    message : str
    nfev : int
    fitted : tuple of str
        Names of the fitted parameters, the order of ``covariance``.
    covariance : ndarray or None
        Covariance of the fitted parameters (units of ``x0``), the Jacobian's ``(J^T J)^-1`` scaled by
        ``max(reduced_chi2, 1)`` and mapped from log space: the basis of a propagated interval.
    """

    params: dict
    params_std: dict
    success: bool
    cost: float
    reduced_chi2: float
    residuals: tuple
    predicted: tuple
    message: str
    nfev: int
    fitted: tuple = ()
    covariance: np.ndarray | None = None
    extension: str = ""          # calibrate_extended: whether and why the extended family was taken


def _pairs(meas: Sequence[object], pred: Sequence[object]) -> list[tuple[int, int | None]]:
    """Pair measured with predicted modes: by tag, then by relative frequency assignment."""
    out: list[tuple[int, int | None]] = []
    used_p: set[int] = set()
    rest_m = []
    for i, m in enumerate(meas):
        t = _tag(m)
        j = next((j for j, p in enumerate(pred) if j not in used_p and t is not None and _tag(p) == t), None)
        if j is not None:
            out.append((i, j))
            used_p.add(j)
        else:
            rest_m.append(i)
    rest_p = [j for j in range(len(pred)) if j not in used_p]
    if rest_m and rest_p:
        fm = np.array([float(_get(meas[i], "frequency_hz")) for i in rest_m])
        fp = np.array([float(_get(pred[j], "frequency_hz")) for j in rest_p])
        cost = np.abs(fm[:, None] - fp[None, :]) / fm[:, None]
        r, c = linear_sum_assignment(cost)
        got = {rest_m[a]: rest_p[b] for a, b in zip(r, c)}
    else:
        got = {}
    out += [(i, got.get(i)) for i in rest_m]
    return sorted(out)


#: Relative step of the fit's finite-difference Jacobian (in the fitted, mostly log-space, parameters). Not
#: scipy's default ``sqrt(eps)`` ~ 1.5e-8: the beam model's frequencies come from an eigen-solution whose
#: rounding moves them by 1e-10-2e-10 of themselves (2-5e-7 of a residual's std, measured 2026-12-18), which
#: that step reads as a Jacobian 3-30 % wrong; in the beam's clamp-tip-modulus valley the trust region then
#: collapsed (``xtol``, reported as converged) at costs up to 50 x the minimum, from 12 of 15 starts on a
#: x0.7 tube and from the nominal start on the five-parameter fit (cost 5.5 against 1.0). 1e-5 (0.001-0.006 %
#: of a parameter) puts the rounding at 1e-3 of a residual per step and a smooth model's truncation error at
#: ~1e-5 of its derivative. ``tests/analysis/test_calibrate_jacobian_step.py`` pins it on a valley.
DIFF_STEP = 1e-5


def calibrate_pylon(
    ground_modes: Sequence[GroundTestPoint],
    model_fn: Callable[[Mapping[str, float], float], Sequence[object]],
    x0: Mapping[str, float],
    *,
    fit: Sequence[str] | None = None,
    bounds: Mapping[str, tuple[float, float]] | None = None,
    fit_damping: bool = True,
    frequency_floor_rel: float = 1e-3,
    damping_floor: float = 2e-4,
    max_nfev: int = 200,
    diff_step: float = DIFF_STEP,
    starts: Sequence[Mapping[str, float]] = (),
    priors: Mapping[str, tuple[float, float]] | None = None,
) -> CalibrationResult:
    """Least-squares fit of model parameters to ground-test modes.

    Parameters
    ----------
    ground_modes : sequence of GroundTestPoint
        Identified modes per rotor speed.
    model_fn : callable ``(params: dict, rpm: float) -> sequence of mode-like``
        The model's modes (``frequency_hz``, ``damping_ratio``, optional
        ``whirl``) for a parameter set at a rotor speed (zero wind).
    x0 : mapping name -> float
        Starting values of all parameters (SI units, e.g. ``K_theta_Nm_rad``).
    fit : sequence of str, optional
        Names of the parameters to fit (default all of ``x0``); the others are
        held at ``x0``.
    bounds : mapping name -> (lo, hi), optional
        Bounds of fitted parameters (default ``(0, inf)``: positive, fitted in
        log space). A parameter with a negative lower bound is fitted linearly.
    fit_damping : bool
        Include the damping-ratio residuals (default True).
    frequency_floor_rel, damping_floor : float
        Lower limits of the std used to normalise the residuals.
    max_nfev : int
        Cap on model evaluations per parameter.
    diff_step : float
        Relative step of the finite-difference Jacobian (:data:`DIFF_STEP`, why it is not ``sqrt(eps)``).
    starts : sequence of mappings, optional
        Further starting points (values overriding ``x0``'s, clipped into the bounds): the fit from each
        is run and the lowest cost kept. Near-degenerate parameters (the beam's modulus against its
        clamp, :mod:`whirlrig.predictions.updating`) leave local minima one start can end in.
    priors : mapping name -> (value, std), optional
        Gaussian priors of fitted parameters, each one more residual ``(u - u_prior) / std`` (for a
        parameter fitted in log space ``u = log p`` and ``std`` is relative): what is known of a
        parameter before the test (a material's modulus) where the test alone leaves a valley. The
        covariance is then the posterior's.

    Returns
    -------
    CalibrationResult
    """
    points = list(ground_modes)
    if not points:
        raise ValueError("ground_modes must hold at least one GroundTestPoint")
    for i, p in enumerate(points):
        if not isinstance(p, GroundTestPoint):
            raise ValueError(f"ground_modes[{i}] must be a GroundTestPoint, got {type(p).__name__}")
        if not p.modes:
            raise ValueError(f"ground_modes[{i}] (rpm {p.rpm}) has no modes")
    if not callable(model_fn):
        raise ValueError("model_fn must be callable (params, rpm) -> modes")
    if not isinstance(x0, Mapping) or not x0:
        raise ValueError("x0 must be a non-empty mapping {parameter name: starting value}")
    names = list(fit) if fit is not None else list(x0)
    unknown = [n for n in names if n not in x0]
    if unknown:
        raise ValueError(f"fit names {unknown} are not in x0 ({list(x0)})")
    bounds = dict(bounds or {})
    bad = [n for n in bounds if n not in names]
    if bad:
        raise ValueError(f"bounds given for parameters that are not fitted: {bad}")
    log_of = {}
    lo_u, hi_u, u0 = [], [], []
    for n in names:
        lo, hi = bounds.get(n, (0.0, math.inf))
        v = float(x0[n])
        if not (lo < hi):
            raise ValueError(f"bounds[{n!r}] must satisfy lo < hi, got {(lo, hi)}")
        if not (lo <= v <= hi):
            raise ValueError(f"x0[{n!r}] = {v} is outside its bounds {(lo, hi)}")
        log_of[n] = lo >= 0
        if log_of[n]:
            if v <= 0:
                raise ValueError(f"x0[{n!r}] must be positive (fitted in log space), got {v}")
            lo_u.append(math.log(lo) if lo > 0 else -np.inf)
            hi_u.append(math.log(hi) if math.isfinite(hi) else np.inf)
            u0.append(math.log(v))
        else:
            lo_u.append(lo)
            hi_u.append(hi)
            u0.append(v)
    u0 = np.array(u0)

    def params_of(u):
        p = {k: float(v) for k, v in x0.items()}
        for k, n in enumerate(names):
            p[n] = float(math.exp(u[k])) if log_of[n] else float(u[k])
        return p

    meas_vals = []
    for p in points:
        vals = []
        for m in p.modes:
            f = float(_get(m, "frequency_hz"))
            z = float(_get(m, "damping_ratio"))
            fs = _get(m, "frequency_std_hz")
            zs = _get(m, "damping_ratio_std")
            fs = float(fs) if fs is not None and math.isfinite(float(fs)) else 0.0
            zs = float(zs) if zs is not None and math.isfinite(float(zs)) else 0.0
            vals.append((f, z, max(fs, frequency_floor_rel * f), max(zs, damping_floor)))
        meas_vals.append(vals)

    prior_rows = []
    for n, (pv, ps) in (priors or {}).items():
        if n not in names:
            raise ValueError(f"priors given for a parameter that is not fitted: {n!r}")
        if not (ps > 0) or (log_of[n] and not pv > 0):
            raise ValueError(f"priors[{n!r}] must be (value, std) with std > 0 (and value > 0 in log space), "
                             f"got {(pv, ps)}")
        prior_rows.append((names.index(n), math.log(pv) if log_of[n] else float(pv), float(ps)))

    def residuals(u):
        prm = params_of(u)
        r = [(u[k] - c) / sd for k, c, sd in prior_rows]
        for p, vals in zip(points, meas_vals):
            pred = list(model_fn(prm, p.rpm))
            for i, j in _pairs(p.modes, pred):
                f, z, sf, sz = vals[i]
                if j is None:
                    r.append(_PENALTY)
                    if fit_damping:
                        r.append(_PENALTY)
                    continue
                r.append((float(_get(pred[j], "frequency_hz")) - f) / sf)
                if fit_damping:
                    r.append((float(_get(pred[j], "damping_ratio")) - z) / sz)
        return np.array(r)

    def u_of(start):
        u = []
        for k, n in enumerate(names):
            v = float(start.get(n, x0[n]))
            u.append(math.log(v) if log_of[n] and v > 0 else (u0[k] if log_of[n] else v))
        return np.clip(np.array(u), np.nextafter(lo_u, np.inf), np.nextafter(hi_u, -np.inf))

    # The trust region in natural units: a log-space parameter's in e-folds, a linear one's in its start's size.
    # Not scipy's x_scale="jac": a parameter the data hardly see (the beam's higher modes' damping) has a
    # near-zero Jacobian column, hence a huge scale, and once the Jacobian's step was fixed (DIFF_STEP) the
    # fit stepped it to e^2800 or to 0 (two campaign ground tests of seed 4242, 2026-12-18).
    x_scale = np.array([1.0 if log_of[n] else max(abs(float(x0[n])), 1e-3) for n in names])
    sol, failed = None, None
    for u_start in [u0] + [u_of(st) for st in starts]:
        try:
            got = least_squares(residuals, u_start, bounds=(lo_u, hi_u), method="trf", x_scale=x_scale,
                                max_nfev=max_nfev * max(1, len(names)), diff_step=diff_step)
        except (ArithmeticError, np.linalg.LinAlgError) as err:
            # a trust-region step far out of the model's range (a log-space parameter stepped to e^2800
            # where its Jacobian column was flat): this start is lost, the others stand
            failed = err
            continue
        if sol is None or got.cost < sol.cost:
            sol = got
    if sol is None:
        raise failed
    prm = params_of(sol.x)
    r = sol.fun
    dof = r.size - len(names)
    chi2 = float(np.sum(r**2) / dof) if dof > 0 else float("nan")
    J = sol.jac
    try:
        cov_u = np.linalg.pinv(J.T @ J) * (max(chi2, 1.0) if math.isfinite(chi2) else 1.0)
        su = np.sqrt(np.clip(np.diag(cov_u), 0, None))
    except np.linalg.LinAlgError:
        cov_u = None
        su = np.full(len(names), np.nan)
    std = {k: 0.0 for k in x0}
    for k, n in enumerate(names):
        std[n] = float(prm[n] * su[k]) if log_of[n] else float(su[k])
    cov = None
    if cov_u is not None:            # d p / d u = p for a log-space parameter, 1 for a linear one
        d = np.array([prm[n] if log_of[n] else 1.0 for n in names])
        cov = d[:, None] * cov_u * d[None, :]
    predicted = tuple(tuple(model_fn(prm, p.rpm)) for p in points)
    return CalibrationResult(prm, std, bool(sol.success), float(sol.cost), chi2, tuple(float(x) for x in r),
                             predicted, str(sol.message), int(sol.nfev), tuple(names), cov)


def _likelihood_ratio(base: CalibrationResult, ext: CalibrationResult, level: float, k: int) -> tuple[float, float]:
    """:func:`calibrate_extended`'s test: ``2 (cost - cost_extended)`` and its limit, the chi-square quantile
    at ``level`` with ``k`` dof times the extended fit's reduced chi-square where that exceeds 1."""
    from scipy.stats import chi2 as _chi2

    red = ext.reduced_chi2 if math.isfinite(ext.reduced_chi2) else 1.0
    return 2.0 * (base.cost - ext.cost), float(_chi2.ppf(level, k)) * max(1.0, red)


#: the level of :func:`calibrate_extended`'s likelihood-ratio test (a false extension in 1 % of ground tests)
EXTENSION_LEVEL = 0.99


def calibrate_extended(ground_modes, model_fn, x0: Mapping[str, float], extra: Mapping[str, float], *,
                       starts: Sequence[Mapping[str, float]] = (), priors: Mapping[str, tuple[float, float]] | None = None,
                       level: float = EXTENSION_LEVEL, label: str | None = None, **kw) -> CalibrationResult:
    """Fit ``x0``'s parameters; fit them with ``extra``'s as well (from ``starts``) and take
    that extended family only when the data reject the smaller one: the likelihood ratio
    ``2 (cost - cost_extended)`` (priors included) exceeds the chi-square quantile at ``level`` with
    ``len(extra)`` degrees of freedom, times the extended fit's reduced chi-square where that exceeds 1
    (the residuals' own scale). Why not always the extended one: near-degenerate added parameters (the
    beam's tube modulus against its clamp, :mod:`whirlrig.predictions.updating`) leave a valley whose
    linearised covariance is too narrow, while the smaller family's is calibrated where it holds the truth.
    The extended fit runs first from the smaller family's optimum alone; ``starts`` are searched only when the
    smaller family fails its goodness of fit or that one fit rejects it (the code's comment says why).
    ``priors`` (of any fitted parameter) enter both fits. ``result.extension`` says what was decided, with the
    numbers (``label`` names the added parameters there)."""
    from scipy.stats import chi2 as _chi2

    fit = kw.pop("fit", None)
    fitted = list(x0) if fit is None else list(fit)
    base = calibrate_pylon(ground_modes, model_fn, x0, fit=fit,
                           priors={k: v for k, v in (priors or {}).items() if k in fitted}, **kw)
    if not extra:
        return base
    names = label or ", ".join(extra)
    ext_fit = None if fit is None else [*fit, *extra]
    positive = {k for k in {**x0, **extra} if (kw.get("bounds") or {}).get(k, (0.0, math.inf))[0] >= 0}
    told = "; priors: " + ", ".join(f"{k} {v:g} +- {100 * sd:g} %" if k in positive else f"{k} {v:g} +- {sd:g}"
                                    for k, (v, sd) in priors.items()) if priors else ""
    # First the extension from the smaller family's optimum (one start, near its minimum): when that family
    # fits the data (chi-square at ``level`` on its degrees of freedom) and the added parameters do not
    # improve it significantly from there, the valley's other minima are not searched. A far minimum lower
    # by the test's margin would need the smaller family to explain the data by compensating parameters,
    # which is what its failed goodness of fit shows (the x0.7 tube: reduced chi2 80).
    warm = {**base.params, **extra}
    dof = len(base.residuals) - len(base.fitted)
    fits = dof > 0 and 2.0 * base.cost <= float(_chi2.ppf(level, dof))
    if fits:
        try:
            lr, limit = _likelihood_ratio(base, calibrate_pylon(ground_modes, model_fn, warm, fit=ext_fit,
                                                                priors=priors, **kw), level, len(extra))
        except (ArithmeticError, np.linalg.LinAlgError):
            lr, limit = math.inf, 0.0
    if fits and lr <= limit:
        return dataclasses.replace(base, extension=f"{names} held at the rig's value: the data do not ask for it "
                                                   f"(the fit without it passes, chi2 {2 * base.cost:.3g} on {dof} "
                                                   f"dof; likelihood ratio {lr:.3g} <= {limit:.3g}, {100 * level:.0f} %){told}")
    ext = calibrate_pylon(ground_modes, model_fn, {**x0, **extra}, fit=ext_fit, starts=[warm, *starts],
                          priors=priors, **kw)
    lr, limit = _likelihood_ratio(base, ext, level, len(extra))
    if lr > limit:
        return dataclasses.replace(ext, extension=f"{names} fitted as well: the data reject the family without it "
                                                  f"(likelihood ratio {lr:.3g} > {limit:.3g}, {100 * level:.0f} %){told}")
    return dataclasses.replace(base, extension=f"{names} held at the rig's value: the data do not ask for it "
                                               f"(likelihood ratio {lr:.3g} <= {limit:.3g}, {100 * level:.0f} %){told}")
