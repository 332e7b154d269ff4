"""Run a study through an executor and assemble its result.

``run_points(study, executor, progress)`` streams the points' results as they finish (progress
bar), keeps every point done when the study is interrupted (Ctrl-C) or a worker dies, and
returns a :class:`PointsRun`; ``sweep_result`` and ``map_result`` turn one into the JSON of
``whirl sweep`` and ``whirl map`` (``uq.uq_result`` for ``whirl uq``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from . import points as _points
from .executor import Chunk, Executor, Lost
from .spec import MonteCarlo, StabilityMap, Sweep

__all__ = ["PointsRun", "run_points", "sweep_result", "map_result", "STABILITY_TOL_1_S", "chunks_of"]

#: a mode counts as unstable when its real part exceeds this [1/s] (doubling time ~80 days): undamped,
#: marginally stable systems (the thesis's maps without damping) otherwise flicker on round-off (~1e-12)
STABILITY_TOL_1_S = 1e-7

#: the function each worker runs on a chunk (one place, so that a test can put a faulty one in)
EVALUATE = {"fn": _points.evaluate_chunk}


@dataclass
class PointsRun:
    """What came back: one result per point (None where missing), and why the missing are missing."""

    results: list
    errors: dict = field(default_factory=dict)       # point index -> the point's own error
    lost: dict = field(default_factory=dict)         # point index -> why its worker died (after retries)
    interrupted: bool = False
    engine: dict = field(default_factory=dict)

    @property
    def done(self) -> int:
        return sum(r is not None for r in self.results)

    def summary(self) -> dict:
        return {"points": len(self.results), "done": self.done, "interrupted": self.interrupted,
                "failed": {str(i): e for i, e in sorted(self.errors.items())},
                "lost": {str(i): e for i, e in sorted(self.lost.items())}, "engine": self.engine}


def chunks_of(kind: str, shared: tuple, items: list, workers: int, max_size: int = 16) -> list[Chunk]:
    """Cut ``items`` into chunks: about 8 per worker (streaming, balance), at most ``max_size`` points each."""
    size = max(1, min(max_size, math.ceil(len(items) / (8 * max(1, workers)))))
    return [Chunk(kind, shared, tuple(range(i, min(i + size, len(items)))), tuple(items[i:i + size]))
            for i in range(0, len(items), size)]


def _work(study) -> tuple[str, tuple]:
    if isinstance(study, StabilityMap):
        return "column", (study.base, study.options, study.v_m_s, study.y)
    if isinstance(study, (Sweep, MonteCarlo)):
        return "point", (study.base, study.options)
    raise TypeError(f"not a study: {type(study).__name__}")


def study_items(study) -> list:
    """The points of a study (for a Monte-Carlo study: its design's runs, then the nominal run)."""
    if isinstance(study, StabilityMap):
        return study.columns()
    if isinstance(study, Sweep):
        return study.points()
    from .uq import sample_inputs

    return sample_inputs(study)[1]


def run_points(study, executor: Executor, progress: Callable[[int], None] | None = None,
               items: list | None = None) -> PointsRun:
    """Evaluate every point of ``study`` on ``executor`` (``items``: the points, if already made)."""
    kind, shared = _work(study)
    items = study_items(study) if items is None else items
    out = PointsRun([None] * len(items), engine=executor.describe())
    fn = EVALUATE["fn"]
    max_size = 16 if kind == "point" else 1
    try:
        for chunk, results in executor.run(fn, chunks_of(kind, shared, items, executor.workers, max_size)):
            if isinstance(results, Lost):
                for i in chunk.indices:
                    out.lost[i] = f"{results.reason} ({results.attempts} attempts)" if results.attempts else results.reason
            else:
                for i, res in zip(chunk.indices, results):
                    if "error" in res:
                        out.errors[i] = res["error"]
                    else:
                        out.results[i] = res
            if progress is not None:
                progress(len(chunk.indices))
    except KeyboardInterrupt:
        out.interrupted = True
    finally:
        executor.close()
    return out


def _column(run: PointsRun, name: str, default=None) -> list:
    return [r[name] if r is not None else default for r in run.results]


def _common(values: list):
    """The value all points share, or None when they differ."""
    known = [v for v in values if v is not None]
    return known[0] if known and all(v == known[0] for v in known) else None


def _tolist(a: np.ndarray) -> list:
    """Nested lists with NaN (a column not done) as None, for JSON."""
    return [[None if not math.isfinite(v) else float(v) for v in row] for row in np.asarray(a, dtype=float)]


def sweep_result(study: Sweep, run: PointsRun) -> dict:
    """The JSON of ``whirl sweep`` (the rotor speed and speed range per point, and shared when they are)."""
    rpms = _column(run, "rotor_speed_rpm")
    ranges = _column(run, "v_range_m_s")
    out = {"param": study.parameter.name, "values": list(study.parameter.values),
           "v_crit_m_s": _column(run, "v_crit_m_s"), "critical_mode": _column(run, "critical_mode"),
           "backward_max_real_part_1_s": _column(run, "backward_max_real_part_1_s"),
           "model": _common(_column(run, "model")), "rotor_speed_rpm": _common(rpms),
           "rotor_speed_rpm_per_point": rpms, "v_range_m_s": _common(ranges), "v_range_m_s_per_point": ranges,
           "study": run.summary()}
    return out


def _crossings(y: np.ndarray, s: np.ndarray, tol: float = STABILITY_TOL_1_S) -> list[float]:
    """y values where s crosses the stability threshold ``tol`` (linear interpolation), in order."""
    out = []
    s = np.asarray(s, dtype=float) - tol
    for i in range(len(y) - 1):
        a, b = s[i], s[i + 1]
        if np.isnan(a) or np.isnan(b):
            continue
        if (a <= 0) != (b <= 0):
            out.append(float(y[i] + (y[i + 1] - y[i]) * (-a) / (b - a)) if b != a else float(y[i]))
    return out


def map_result(study: StabilityMap, run: PointsRun) -> dict:
    """The JSON of ``whirl map`` (arrays indexed [iy][ix]; a missing column is NaN -> null)."""
    xs, ys = np.asarray(study.x.values), np.asarray(study.y.values)
    nan_col = {k: [math.nan] * len(ys) for k in ("sigma_backward", "sigma_forward", "f_backward_hz", "f_forward_hz",
                                                 "sigma_max", "v_m_s", "rotor_speed_rpm")}
    cols = [c if c is not None else nan_col for c in run.results]

    def grid(name):
        return np.array([[cols[ix][name][iy] for ix in range(len(xs))] for iy in range(len(ys))], dtype=float)

    sig_b, sig_f, sig_all = grid("sigma_backward"), grid("sigma_forward"), grid("sigma_max")
    sig_w = np.maximum(sig_b, sig_f)
    done = [c for c in run.results if c is not None]
    boundary = [{"x": float(xs[ix]), "y_whirl": _crossings(ys, sig_w[:, ix]),
                 "y_any_mode": _crossings(ys, sig_all[:, ix])} for ix in range(len(xs))]
    v_grid, rpm_grid = grid("v_m_s"), grid("rotor_speed_rpm")

    def shared(g):
        finite = g[np.isfinite(g)]
        return float(finite[0]) if finite.size and np.allclose(finite, finite[0], rtol=0, atol=1e-9) else None

    with np.errstate(invalid="ignore"):
        unstable_w, unstable_a = sig_w > STABILITY_TOL_1_S, sig_all > STABILITY_TOL_1_S
    return {
        "x_key": study.x.name, "x": [float(x) for x in xs], "y_key": study.y.name, "y": [float(y) for y in ys],
        "v_m_s": shared(v_grid), "rotor_speed_rpm": shared(rpm_grid), "rotor_speed_rpm_grid": _tolist(rpm_grid),
        "model": done[0]["model"] if done else None, "n_dof": done[0]["n_dof"] if done else None,
        "aero": done[0]["aero"] if done else study.options.aero is not False,
        "sigma_whirl_1_s": _tolist(sig_w), "sigma_backward_1_s": _tolist(sig_b), "sigma_forward_1_s": _tolist(sig_f),
        "sigma_any_mode_1_s": _tolist(sig_all), "f_backward_hz": _tolist(grid("f_backward_hz")),
        "f_forward_hz": _tolist(grid("f_forward_hz")), "stability_tolerance_1_s": STABILITY_TOL_1_S,
        "unstable_whirl": unstable_w.tolist(), "unstable_any_mode": unstable_a.tolist(), "boundary": boundary,
        "tracking": {"min_row_index": min((c["min_row_index"] for c in done), default=None),
                     "min_column_index": min((c["min_column_index"] for c in done), default=None),
                     "refinements": sum(c["refinements"] for c in done)},
        "study": run.summary(),
    }
