"""What a worker does with a study's points: predict each point's rig, reusing what it built.

Runs in the worker processes (local pool or Dask workers) and, for a serial study, in this one.
A worker keeps one :class:`ModelCache` for its lifetime (``WORKER_CACHE``, the one piece of
per-process state of the study engine): the propeller's data files are read once, the rotor,
its inertia, the blade structure and the BEMT inflow (remembered per operating point) are built
once per propeller description, and a whole model (with its structural matrices per rotor speed)
is reused by every point that differs from it only in the operating point. A point's rig is
always validated and read whole: the rotor speed and the airspeed grid come from it.
"""

from __future__ import annotations

import json
import threading
from collections import Counter, OrderedDict
from typing import Any

import numpy as np

from ...base.errors import RigError
from .executor import Chunk

__all__ = ["ModelCache", "WORKER_CACHE", "evaluate_chunk", "predict_point", "map_column", "POINT_ERRORS"]

#: rig sections the whirl model does not read (a point differing only there reuses the whole model)
_NOT_MODEL = ("operating", "name", "description", "devices", "sim", "_source")

#: the failures of one point that the study reports as that point's error and goes on
POINT_ERRORS = (RigError, ValueError, ArithmeticError, np.linalg.LinAlgError)


def _key(*parts: Any) -> str:
    return json.dumps(parts, sort_keys=True, default=repr)


class ModelCache:
    """Models, propeller parts and unscaled rotors of a worker, each built once (LRU of ``size``)."""

    def __init__(self, size: int = 8):
        self.size = int(size)
        self._stores: dict[str, OrderedDict] = {"model": OrderedDict(), "parts": OrderedDict(), "rotor": OrderedDict()}
        self.builds: Counter = Counter()          # what was built, per kind (tests and benchmarks read it)
        self._lock = threading.Lock()

    def clear(self) -> None:
        for store in self._stores.values():
            store.clear()
        self.builds.clear()

    def _get(self, kind: str, key: str, build):
        store = self._stores[kind]
        with self._lock:                          # a Dask worker may run several threads
            if key in store:
                store.move_to_end(key)
                return store[key]
        value = build()
        with self._lock:
            self.builds[kind] += 1
            store[key] = value
            if len(store) > self.size:
                store.popitem(last=False)
        return value

    def model(self, rig, *, rigid_blades: bool = False, aero: bool | None = None):
        """The whirl model of ``rig`` (:func:`~whirlrig.predictions.model.build_model`), reused when only
        sections outside the model differ (the operating point)."""
        from ...predictions.model import build_model, uses_flexible_blades

        d = rig.to_dict()
        flexible = False if rigid_blades else uses_flexible_blades(rig)
        key = _key({k: v for k, v in d.items() if k not in _NOT_MODEL}, flexible, aero)
        return self._get("model", key, lambda: build_model(rig, flexible=flexible, aero=aero,
                                                           parts=self.parts(rig, d, flexible)))

    def parts(self, rig, d: dict, structure: bool):
        """Rotor, inertia, inflow function and (flexible model) blade structure, once per propeller."""
        from ...predictions.flexible import PROPELLER_SECTIONS, propeller_parts
        from ...predictions.geometry import rotor_from_rig

        key = _key({k: d.get(k) for k in PROPELLER_SECTIONS + ("_dir",)}, structure)
        return self._get("parts", key, lambda: propeller_parts(
            rig, rotor=rotor_from_rig(rig, unscaled=self.unscaled_rotor(rig, d)), structure=structure))

    def unscaled_rotor(self, rig, d: dict):
        """The rotor from the data files (read once per worker), before the propeller scales."""
        from ...predictions.geometry import unscaled_rotor_from_rig
        from ...predictions.propeller_scales import SCALE_KEYS

        prop = json.loads(json.dumps(d["propeller"], default=repr))
        for dotted in SCALE_KEYS:
            section, name = dotted.split(".")
            prop.get(section, {}).pop(name, None)
        return self._get("rotor", _key(prop, d.get("_dir")), lambda: unscaled_rotor_from_rig(rig))


#: the worker's cache (one per process: a worker's lifetime is the study's, or the cluster's)
WORKER_CACHE = ModelCache()


def _mode_frequency_at(mode, v: float) -> float | None:
    if v is None:
        return None
    return float(np.interp(v, mode.v_m_s, mode.frequency_hz))


def predict_point(base, options, values: dict, cache: ModelCache | None = None) -> dict:
    """V_crit, the critical mode and the whirl frequencies of the base rig with ``values`` set."""
    from ...predictions.model import rpm_to_rad_s
    from ...predictions.predict import predict

    cache = WORKER_CACHE if cache is None else cache
    rig = base.rig(values)
    model = cache.model(rig, rigid_blades=options.rigid_blades, aero=options.aero)
    grid = options.grid(rig)
    rpm = float(rig.operating.rotor_speed_rpm)
    pred = predict(model, grid, rpm_to_rad_s(rpm), rpm=rpm)
    b, f = pred.mode("backward"), pred.mode("forward")
    crit = pred.mode(pred.critical_mode) if pred.critical_mode else None
    return {"v_crit_m_s": pred.v_crit_m_s, "critical_mode": pred.critical_mode,
            "backward_max_real_part_1_s": float(np.max(b.real_part_1_s)), "model": pred.model,
            "rotor_speed_rpm": rpm, "v_range_m_s": [float(grid[0]), float(grid[-1])],
            "f_backward_hz": float(b.frequency_hz[0]), "f_forward_hz": float(f.frequency_hz[0]),
            "f_critical_hz": _mode_frequency_at(crit, pred.v_crit_m_s) if crit else None}


def map_column(base, options, v_m_s, x_values: dict, y, cache: ModelCache | None = None) -> dict:
    """One column of a stability map (fixed x, all y values of the :class:`~.spec.Parameter` ``y``).

    The two whirl modes (:func:`~whirlrig.predictions.modes.whirl_candidates`, backward/forward by the
    phase Delta) are identified at the lowest y where they whirl
    in opposite directions (a soft support can diverge instead of whirling), then tracked along
    y both ways with the left/right-eigenvector tracker (Section 3.6, automatic step refinement
    where modes veer). Each y's rig gives the model, the rotor speed and (``v_m_s`` None) the
    airspeed ``free_stream_max_m_s``.
    """
    from ...predictions.eigen import eigen
    from ...predictions.model import rpm_to_rad_s
    from ...predictions.modes import pylon_shape, whirl_candidates
    from ...predictions.tracking import track_modes

    cache = WORKER_CACHE if cache is None else cache
    solved: dict = {}

    def solve_full(yv: float):
        key = round(float(yv), 12)
        if key not in solved:
            rig = base.rig({**x_values, **y.at(yv)})
            m = cache.model(rig, rigid_blades=options.rigid_blades, aero=options.aero)
            v = float(rig.operating.free_stream_max_m_s if v_m_s is None else v_m_s)
            ss = m.state_space(v, rpm_to_rad_s(rig.operating.rotor_speed_rpm))
            solved[key] = (m, ss, eigen(ss.A))
        return solved[key]

    ys = np.asarray(y.values, dtype=float)

    def whirl_pair(iy: int):
        """(backward, forward) at ys[iy]: the two oscillatory modes of largest pylon share, or None."""
        m, ss, sol = solve_full(float(ys[iy]))
        if np.count_nonzero(sol.eigenvalues.imag > 1e-9) < 2:
            return None
        cand = whirl_candidates(sol, ss.system.M, m.theta_index, m.psi_index, getattr(m, "pylon_indices", None))
        ph = {int(j): pylon_shape(sol, int(j), ss.n_dof, m.theta_index, m.psi_index).phase_deg for j in cand}
        b = int(max(cand, key=lambda j: ph[int(j)]))
        f = int(min(cand, key=lambda j: ph[int(j)]))
        if not (ph[b] > 0 > ph[f]):          # not one backward and one forward whirl: no clear pair here
            return None
        return b, f

    start = next((i for i in range(ys.size) if whirl_pair(i) is not None), None)
    if start is None:
        raise ValueError(f"no backward/forward whirl pair anywhere along {y.name} at {x_values}")
    backward, forward = whirl_pair(start)
    m0, ss0, _ = solve_full(float(ys[start]))
    tracked = {start: solve_full(float(ys[start]))[2]}
    n_r = n_c = float("inf")
    refinements = 0
    for direction in (+1, -1):
        seg = ys[start:] if direction > 0 else ys[start::-1]
        if seg.size < 2:
            continue
        tr = track_modes(lambda p: solve_full(direction * p)[2], direction * seg, monitor=[backward, forward])
        for k, i in enumerate(np.flatnonzero(tr.on_grid)):
            tracked[start + direction * k] = tr.solutions[i]
        if tr.row_index.size:
            n_r = min(n_r, float(tr.row_index[:, [backward, forward]].min()))
            n_c = min(n_c, float(tr.column_index[:, [backward, forward]].min()))
        refinements += int(tr.refinements)
    out = {"sigma_backward": [], "sigma_forward": [], "f_backward_hz": [], "f_forward_hz": [], "sigma_max": [],
           "v_m_s": [], "rotor_speed_rpm": [], "model": m0.name, "aero": bool(m0.aero_enabled),
           "n_dof": int(ss0.n_dof), "min_row_index": n_r, "min_column_index": n_c, "refinements": refinements,
           "identified_at": float(ys[start])}
    for iy, yv in enumerate(ys):
        lb, lf = tracked[iy].eigenvalues[backward], tracked[iy].eigenvalues[forward]
        _, ss, sol = solve_full(float(yv))
        out["sigma_backward"].append(float(lb.real))
        out["sigma_forward"].append(float(lf.real))
        out["f_backward_hz"].append(float(abs(lb.imag)) / (2 * np.pi))
        out["f_forward_hz"].append(float(abs(lf.imag)) / (2 * np.pi))
        out["sigma_max"].append(float(np.max(sol.eigenvalues.real)))
        out["v_m_s"].append(float(ss.v_m_s))
        out["rotor_speed_rpm"].append(float(ss.omega_rad_s) * 60 / (2 * np.pi))
    return out


def _evaluate(kind: str, shared: tuple, item) -> dict:
    if kind == "point":
        base, options = shared
        return predict_point(base, options, item)
    base, options, v_m_s, y = shared
    return map_column(base, options, v_m_s, item, y)


def evaluate_chunk(chunk: Chunk) -> list:
    """The results of a chunk's points, in order; a point that fails gets ``{"error": message}``."""
    out = []
    for item in chunk.items:
        try:
            out.append(_evaluate(chunk.kind, chunk.shared, item))
        except POINT_ERRORS as err:
            out.append({"error": f"{type(err).__name__}: {err}" if not isinstance(err, RigError) else str(err)})
    return out
