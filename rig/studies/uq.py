"""Monte-Carlo uncertainty of the flutter speed: inputs, Saltelli's design, V_crit statistics, Sobol' indices.

Steps
-----
1. Inputs: rig keys with a distribution (:class:`~.spec.Distribution`: normal, uniform,
   lognormal, relative to the rig's value or absolute), from ``--vary KEY=DIST``, an
   uncertainty file (``inputs:`` mapping) and optionally a calibration's fitted values and
   covariance (correlated normal inputs).
2. Design: Saltelli's scheme on a scrambled Sobol' sequence (SALib), N base samples ->
   N (g + 2) model runs for g independent groups (first-order and total indices, no second
   order). Correlated inputs are one group and are coupled by a Gaussian copula applied to the
   group's columns (z = Phi^-1(u) L^T, u' = Phi(z), x = F^-1(u')): swapping a whole group between
   the design's matrices keeps the correlation inside it, so the group indices stay valid.
3. Every run is a point of the study (:func:`~.points.predict_point`), plus one at the nominal
   values.
4. Statistics: every run of the design is a draw from the inputs' joint distribution (the rows
   are not independent of each other, which leaves the estimates unbiased); V_crit outside the
   airspeed range is censored: "no crossing" (stable throughout) counts as above the range's
   top, "unstable at the lowest speed" as below its bottom. Quantiles use the inverted CDF
   (no interpolation across a censored value). P(V_crit < v) carries a binomial standard error
   counted on the 2N independent rows only (conservative).
5. Sobol' indices of V_crit (SALib's estimator, bootstrap confidence intervals) per group;
   censored runs enter at the range's end they lie beyond, and the result says how many did.
"""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

import numpy as np

from ...base.config import load_yaml
from ...base.errors import ConfigError
from .spec import Distribution, MonteCarlo, UncertainInput

__all__ = ["resolve_inputs", "load_uncertainty_file", "calibration_inputs", "sample_inputs", "uq_result",
           "QUANTILES"]

QUANTILES = (0.01, 0.05, 0.1, 0.25, 0.5, 0.75, 0.9, 0.95, 0.99)


def resolve_inputs(base, specs: dict, where: str) -> list[UncertainInput]:
    """``{key: "normal:5%", ...}`` -> inputs with their distributions about the base rig's values."""
    out = []
    for key, text in specs.items():
        keys = [k.strip() for k in key.split(",")]
        if not all(keys):
            raise ConfigError(where, key, "one dotted key or several joined by commas", key)
        nominals = [base.nominal(k, where) for k in keys]
        nominal = nominals[0]
        if any(n != nominal for n in nominals[1:]):
            raise ConfigError(where, key, "keys joined by commas with the same value in the rig (they are set "
                              "together)", nominals)
        dist = Distribution.parse(text, nominal, where, key)
        out.append(UncertainInput(key, dist, None if nominal is None or isinstance(nominal, bool)
                                  else _float_or_none(nominal), str(text)))
    return out


def _float_or_none(x):
    try:
        return float(x)
    except (TypeError, ValueError):
        return None


def parse_vary(items: list[str]) -> dict:
    """``--vary KEY=DIST`` strings -> {key: DIST}; a key given twice is an error."""
    out: dict = {}
    for text in items:
        key, sep, dist = text.partition("=")
        key = key.strip()
        if not sep or not key or not dist.strip():
            raise ConfigError("--vary", text, "KEY=DIST, e.g. pylon.damping_pitch_N_m_s_rad=lognormal:30%", text)
        if key in out:
            raise ConfigError("--vary", key, "each key once", text)
        out[key] = dist.strip()
    return out


def load_uncertainty_file(path) -> dict:
    """An uncertainty file: ``inputs:`` a mapping of rig key -> DIST (the ``--vary`` syntax)."""
    data = load_yaml(path)
    if not isinstance(data, dict) or not isinstance(data.get("inputs"), dict) or not data["inputs"]:
        raise ConfigError(str(path), "inputs", "a mapping of rig keys to distributions, e.g. "
                          "'pylon.material.young_Pa: normal:10%'", data if not isinstance(data, dict) else data.get("inputs"))
    unknown = sorted(set(data) - {"inputs", "description"})
    if unknown:
        raise ConfigError(str(path), unknown[0], "(the file has 'inputs' and 'description')", None, unknown=True)
    for key, text in data["inputs"].items():
        if not isinstance(text, str):
            raise ConfigError(str(path), f"inputs.{key}", "a distribution such as normal:5% (a text)", text)
    return dict(data["inputs"])


def calibration_inputs(path) -> tuple[list[UncertainInput], np.ndarray]:
    """Correlated normal inputs from a calibration's JSON (``whirl calibrate --json``).

    Reads ``fitted`` (key -> value) and either ``covariance: {keys: [...], matrix: [[...]]}``
    or ``fitted_std`` (independent, except that a ``symmetric`` fit's pitch and yaw values are one
    parameter: correlation 1). Keys without a dot are pylon keys (``pylon.`` is added).
    Returns the inputs and their correlation matrix.
    """
    src = str(path)
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as err:
        raise ConfigError(src, "<file>", "a readable calibration JSON file", err.strerror) from err
    except json.JSONDecodeError as err:
        raise ConfigError(src, f"line {err.lineno}", "JSON (whirl calibrate --json)", err.msg) from err
    fitted = data.get("fitted") if isinstance(data, dict) else None
    if not isinstance(fitted, dict) or not fitted:
        raise ConfigError(src, "fitted", "the fitted values of a calibration (whirl calibrate --json)", fitted)
    cov_block = data.get("covariance")
    if cov_block is not None:
        keys = list(cov_block.get("keys", []))
        cov = np.asarray(cov_block.get("matrix"), dtype=float)
        if cov.shape != (len(keys), len(keys)) or not np.allclose(cov, cov.T) or np.any(np.diag(cov) < 0):
            raise ConfigError(src, "covariance.matrix", f"a symmetric {len(keys)} x {len(keys)} matrix with a "
                              "non-negative diagonal (one row per covariance.keys)", cov.tolist())
    else:
        std = data.get("fitted_std") or {}
        keys = [k for k in fitted if float(std.get(k, 0.0) or 0.0) > 0]
        sd = np.array([float(std[k]) for k in keys])
        corr = np.eye(len(keys))
        if data.get("symmetric"):       # one stiffness and one damping fitted for both planes: the same value
            for i, a in enumerate(keys):
                for j, b in enumerate(keys):
                    if a.replace("pitch", "yaw") == b.replace("pitch", "yaw"):
                        corr[i, j] = 1.0
        cov = corr * np.outer(sd, sd)
    missing = [k for k in keys if k not in fitted]
    if missing:
        raise ConfigError(src, f"fitted.{missing[0]}", "a fitted value for every covariance key", None, missing=True)
    sd = np.sqrt(np.diag(cov))
    keep = sd > 0
    keys, cov, sd = [k for k, kp in zip(keys, keep) if kp], cov[np.ix_(keep, keep)], sd[keep]
    if not keys:
        raise ConfigError(src, "fitted_std", "a positive standard deviation for at least one fitted value", None)
    inputs = [UncertainInput(k if "." in k else f"pylon.{k}", Distribution("normal", float(fitted[k]), float(s)),
                             float(fitted[k]), f"calibration {Path(src).name}") for k, s in zip(keys, sd)]
    return inputs, cov / np.outer(sd, sd)


def _copula_factor(corr: np.ndarray) -> np.ndarray:
    """L with L L^T = corr, also for a singular (e.g. symmetric-fit, perfectly correlated) matrix."""
    w, v = np.linalg.eigh(0.5 * (corr + corr.T))
    return v * np.sqrt(np.clip(w, 0.0, None))


def _problem(study: MonteCarlo) -> dict:
    keys = [u.key for u in study.inputs]
    problem = {"num_vars": len(keys), "names": keys, "bounds": [[0.0, 1.0]] * len(keys)}
    groups = list(study.groups) if study.groups else keys
    if len(set(groups)) < len(keys):
        problem["groups"] = groups
    return problem


def _n_groups(study: MonteCarlo) -> int:
    return len(set(study.groups)) if study.groups else len(study.inputs)


def sample_inputs(study: MonteCarlo) -> tuple[np.ndarray, list[dict]]:
    """The design's input values X (runs x inputs) and the runs as ``{key: value}`` (the nominal run last)."""
    from scipy.special import ndtr, ndtri
    from SALib.sample import sobol as saltelli

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")          # Sobol' balance is best at powers of 2; any N stays unbiased
        U = saltelli.sample(_problem(study), int(study.base_samples), calc_second_order=False, scramble=True,
                            seed=int(study.seed))
    if study.correlation is not None:
        corr = np.asarray(study.correlation, dtype=float)
        coupled = np.flatnonzero(np.any(np.abs(corr - np.eye(len(corr))) > 0, axis=1))
        if coupled.size:
            L = _copula_factor(corr[np.ix_(coupled, coupled)])
            U[:, coupled] = ndtr(ndtri(np.clip(U[:, coupled], 1e-12, 1 - 1e-12)) @ L.T)
    X = np.column_stack([u.distribution.ppf(U[:, i]) for i, u in enumerate(study.inputs)])
    runs = [_point(study.inputs, row) for row in X]
    nominal = _point(study.inputs, [u.nominal if u.nominal is not None else u.distribution.mean for u in study.inputs])
    return X, runs + [nominal]


def _point(inputs, values) -> dict:
    out: dict = {}
    for u, v in zip(inputs, values):
        out.update(u.at(float(v)))
    return out


def _censored(run: dict, v_range: list) -> float:
    """V_crit, or the range end it lies beyond (+-inf marks which)."""
    if run["v_crit_m_s"] is not None:
        return float(run["v_crit_m_s"])
    return math.inf if run["backward_max_real_part_1_s"] < 0 else -math.inf


def _quantiles(x: np.ndarray) -> dict:
    if x.size == 0:
        return {}
    q = np.quantile(x, QUANTILES, method="inverted_cdf")
    return {f"{p:g}": (float(v) if math.isfinite(v) else None) for p, v in zip(QUANTILES, q)}


def _spread(x) -> dict:
    x = np.asarray([v for v in x if v is not None and math.isfinite(v)], dtype=float)
    if x.size == 0:
        return {"n": 0}
    return {"n": int(x.size), "mean": float(x.mean()), "std": float(x.std(ddof=1)) if x.size > 1 else 0.0,
            "quantiles": _quantiles(x)}


def _sobol(study: MonteCarlo, vc: np.ndarray, ok: np.ndarray, v_range: list) -> dict:
    from SALib.analyze import sobol

    if not ok.all():
        return {"skipped": f"Sobol' indices need every run of Saltelli's design; {int((~ok).sum())} failed or were lost"}
    y = np.clip(vc, v_range[0], v_range[1])
    if np.ptp(y) == 0:
        return {"skipped": "V_crit is the same in every run (or beyond the airspeed range in every run)"}
    problem = _problem(study)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        si = sobol.analyze(problem, y, calc_second_order=False, num_resamples=200, conf_level=0.95,
                           seed=int(study.seed))
    names = list(dict.fromkeys(problem.get("groups", problem["names"])))
    return {"output": "v_crit_m_s", "groups": names,
            "members": {g: [k for k, gg in zip(problem["names"], problem.get("groups", problem["names"])) if gg == g]
                        for g in names},
            "S1": [float(v) for v in si["S1"]], "S1_conf95": [float(v) for v in si["S1_conf"]],
            "ST": [float(v) for v in si["ST"]], "ST_conf95": [float(v) for v in si["ST_conf"]],
            "censored_runs": int(np.sum(~np.isfinite(vc))),
            "note": "first-order (S1) and total (ST) indices of V_crit; censored runs enter at the range end "
                    "they lie beyond"}


def json_safe(x):
    """``x`` with every non-finite float as None (strict JSON)."""
    if isinstance(x, dict):
        return {k: json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_safe(v) for v in x]
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def uq_result(study: MonteCarlo, run, X: np.ndarray) -> dict:
    """The JSON of ``whirl uq`` from the runs (``run.results``: the design's runs, then the nominal run)."""
    return json_safe(_uq_result(study, run, X))


def _uq_result(study: MonteCarlo, run, X: np.ndarray) -> dict:
    results, nominal = run.results[:-1], run.results[-1]
    done = [r for r in results if r is not None]
    v_range = next((r["v_range_m_s"] for r in done), None) or [math.nan, math.nan]
    ok = np.array([r is not None for r in results])
    vc = np.array([_censored(r, v_range) if r is not None else math.nan for r in results])
    vd = vc[ok]
    n_ind = 2 * int(study.base_samples)
    below = []
    for v in study.flutter_below_m_s:
        p = float(np.mean(vd < v)) if vd.size else math.nan
        below.append({"below_m_s": float(v), "probability": p,
                      "std": math.sqrt(p * (1 - p) / n_ind) if vd.size else None})
    modes = [r["critical_mode"] for r in done]
    return {
        "model": next((r["model"] for r in done), None),
        "rotor_speed_rpm": next((r["rotor_speed_rpm"] for r in done), None), "v_range_m_s": v_range,
        "inputs": [{"key": u.key, "spec": u.spec, "nominal": u.nominal, "distribution": u.distribution.describe(),
                    "group": (study.groups[i] if study.groups else u.key)} for i, u in enumerate(study.inputs)],
        "correlation": None if study.correlation is None else np.asarray(study.correlation).tolist(),
        "design": {"method": "Saltelli, scrambled Sobol' sequence (SALib)", "base_samples": int(study.base_samples),
                   "groups": _n_groups(study), "model_runs": len(results), "seed": int(study.seed)},
        "nominal": None if nominal is None else {k: nominal[k] for k in ("v_crit_m_s", "critical_mode",
                                                                          "f_backward_hz", "f_forward_hz")},
        "v_crit": {"runs": int(vd.size), "mean_of_crossings": float(np.mean(vd[np.isfinite(vd)])) if np.isfinite(vd).any() else None,
                   "std_of_crossings": float(np.std(vd[np.isfinite(vd)], ddof=1)) if np.isfinite(vd).sum() > 1 else None,
                   "quantiles_m_s": _quantiles(vd), "no_crossing_stable": int(np.sum(vd == math.inf)),
                   "unstable_at_lowest_speed": int(np.sum(vd == -math.inf)),
                   "critical_mode": {m: modes.count(m) for m in sorted(set(m for m in modes if m))}},
        "flutter_probability": below,
        "frequency_hz": {"backward_at_v_min": _spread(r["f_backward_hz"] for r in done),
                         "forward_at_v_min": _spread(r["f_forward_hz"] for r in done),
                         "critical_mode_at_v_crit": _spread(r["f_critical_hz"] for r in done)},
        "sobol": _sobol(study, vc, ok, v_range),
        "samples": {"v_crit_m_s": [None if not math.isfinite(v) else float(v) for v in vc],
                    "inputs": np.asarray(X).tolist()},
        "study": run.summary(),
    }
