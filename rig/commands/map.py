"""``whirl map``: stability map over two rig parameters at one airspeed (thesis Section 3.1.12,
Figures 3.9, B.1-B.10, 4.27), on all cores.

For each value of ``--x`` (one task per value, run in worker processes) the model is
evaluated over the ``--y`` values at the airspeed ``--v``; the two whirl modes (the two
oscillatory modes of largest pylon share of the kinetic-energy norm, backward/forward by
the phase Delta) are identified at the lowest ``--y`` value where they whirl in opposite
directions (a soft support can diverge instead of whirling), then tracked along ``--y`` both ways with the left/right-eigenvector tracker
(Section 3.6, automatic step refinement where modes veer). The map value is the largest
real part of the tracked whirl modes; the largest real part of *all* modes is reported too
(a blade-mode or ground-resonance instability need not be a whirl mode). The
stable/unstable boundary is where the map value crosses zero (in practice the small
threshold ``STABILITY_TOL_1_S``, so that undamped marginal systems do not flicker on
round-off) along ``--y``, by linear interpolation between grid points.

A key may name several rig values joined by commas, set to the same number, e.g.
``--y pylon.stiffness_pitch_Nm_rad,pylon.stiffness_yaw_Nm_rad=1e5:4e6:25`` for K_theta = K_psi.
The per-task payload is the raw rig mapping and the override strings (small); each
worker builds its propeller once per task when only non-propeller keys vary along y.
"""

from __future__ import annotations

import json
import math
import os

import numpy as np

from ._common import add_rig_arguments, rotor_speed_option
from ._paths import output_dir
from ...base.config import config_path, load_rig, load_yaml, rig_from_dict
from ...base.errors import ConfigError
from ._common import parse_param_range

__all__ = ["configure", "run", "map_column", "compute_map", "STABILITY_TOL_1_S"]

#: a mode counts as unstable when its real part exceeds this [1/s] (doubling time ~80 days): undamped,
#: marginally stable systems (the thesis's maps without damping) otherwise flicker on round-off (~1e-12)
STABILITY_TOL_1_S = 1e-7


def configure(p):
    p.description = ("Stability map of the whirl modes over two rig parameters at one airspeed: the largest "
                     "real part of the tracked whirl modes and the stable/unstable boundary. Each --x value "
                     "runs in its own worker process (all cores).")
    add_rig_arguments(p)
    p.add_argument("--x", required=True, metavar="KEY=LO:HI:N",
                   help="first parameter and its range with N points, e.g. propeller.blade.EI_out_of_plane_N_m2="
                        "2000:40000:12; several keys may be joined by commas to set them together")
    p.add_argument("--y", required=True, metavar="KEY=LO:HI:N",
                   help="second parameter, e.g. pylon.stiffness_pitch_Nm_rad,pylon.stiffness_yaw_Nm_rad=1e5:4e6:20")
    p.add_argument("--v", type=float, metavar="M_S", help="airspeed in m/s (default: the rig's free_stream_max_m_s)")
    p.add_argument("--rpm", type=float, metavar="RPM", help="rotor speed in rpm (default: the rig's rotor_speed_rpm)")
    p.add_argument("--log-x", action="store_true", help="logarithmic spacing of the --x values")
    p.add_argument("--log-y", action="store_true", help="logarithmic spacing of the --y values")
    p.add_argument("--rigid-blades", action="store_true", help="use the rigid-blade model")
    p.add_argument("--no-aero", action="store_true", help="drop the aerodynamic forces")
    p.add_argument("--jobs", type=int, default=None, metavar="N", help="worker processes (default: all cores)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    p.add_argument("--plot", metavar="DIR", help="write a PNG of the map with its boundary to DIR")


def _keys(spec_key: str, option: str) -> list[str]:
    keys = [k.strip() for k in spec_key.split(",")]
    if not all(keys):
        raise ConfigError(option, spec_key, "one dotted key or several joined by commas", spec_key)
    return keys


def _values(spec: str, option: str, log: bool) -> tuple[list[str], np.ndarray]:
    key, values = parse_param_range(spec, option, count=True)
    if log:
        if values[0] <= 0:
            raise ConfigError(option, key, "a positive LO for logarithmic spacing", values[0])
        values = np.geomspace(values[0], values[-1], values.size)
    return _keys(key, option), values


def _set(keys, value) -> list[str]:
    return [f"{k}={float(value)!r}" for k in keys]


def _touches_propeller(keys) -> bool:
    from ...predictions.flexible import PROPELLER_SECTIONS

    return any(k.split(".")[0] in PROPELLER_SECTIONS for k in keys)


def map_column(task: dict) -> dict:
    """One column of the map (fixed x, all y): pure of I/O, runs in a worker process.

    ``task`` keys: raw, source, overrides, x_keys, x, y_keys, y, v, rpm, rigid, aero.
    """
    from ...predictions.eigen import eigen
    from ...predictions.flexible import build_flexible_model, propeller_parts
    from ...predictions.model import ModelView, build_model, rpm_to_rad_s
    from ...predictions.modes import pylon_shape, whirl_candidates
    from ...predictions.tracking import track_modes

    raw, source = task["raw"], task["source"]
    base = list(task["overrides"]) + _set(task["x_keys"], task["x"])
    omega = rpm_to_rad_s(task["rpm"])
    v = float(task["v"])
    aero = bool(task["aero"])
    reuse = not task["rigid"] and not _touches_propeller(task["y_keys"])
    parts_box: dict = {}

    def model_at(yv: float):
        rig = rig_from_dict(raw, source, base + _set(task["y_keys"], yv))
        if task["rigid"]:
            return build_model(rig, flexible=False, aero=aero)
        if not reuse:
            return build_model(rig, aero=aero)
        if "parts" not in parts_box:
            from ...predictions.model import uses_flexible_blades

            if not uses_flexible_blades(rig):
                parts_box["parts"] = None
            else:
                parts_box["parts"] = propeller_parts(rig)
        if parts_box["parts"] is None:
            return build_model(rig, aero=aero)
        return ModelView(build_flexible_model(rig, parts=parts_box["parts"]), aero)

    cache: dict = {}

    def solve_full(yv: float):
        key = round(float(yv), 12)
        if key not in cache:
            m = model_at(yv)
            ss = m.state_space(v, omega)
            cache[key] = (m, ss, eigen(ss.A))
        return cache[key]

    ys = np.asarray(task["y"], dtype=float)

    def whirl_pair(iy: int):
        """(backward, forward, clarity) at ys[iy]: the two oscillatory modes of largest pylon share."""
        m, ss, sol = solve_full(float(ys[iy]))
        positive = np.flatnonzero(sol.eigenvalues.imag > 1e-9)
        if positive.size < 2:
            return None
        cand = whirl_candidates(sol, ss.system.M, m.theta_index, m.psi_index, getattr(m, "pylon_indices", None))
        ph = {int(j): pylon_shape(sol, int(j), ss.n_dof, m.theta_index, m.psi_index).phase_deg for j in cand}
        b = int(max(cand, key=lambda j: ph[int(j)]))
        f = int(min(cand, key=lambda j: ph[int(j)]))
        if not (ph[b] > 0 > ph[f]):          # not one backward and one forward whirl: no clear pair here
            return None
        return b, f

    # identify the whirl pair at the lowest y where it is clear (two oscillatory modes of largest pylon
    # share whirling in opposite directions), then track it both ways along y
    start = next((i for i in range(ys.size) if whirl_pair(i) is not None), None)
    if start is None:
        raise ValueError(f"no backward/forward whirl pair anywhere along {task['y_keys']} at x = {task['x']}")
    backward, forward = whirl_pair(start)
    m0, ss0, _ = solve_full(float(ys[start]))
    n = ss0.n_dof
    tracked = {start: solve_full(float(ys[start]))[2]}
    n_r = n_c = float("inf")
    refinements = 0
    for direction in (+1, -1):
        seg = ys[start:] if direction > 0 else ys[start::-1]
        if seg.size < 2:
            continue
        tr = track_modes(lambda p: solve_full(direction * p)[2], direction * seg, monitor=[backward, forward])
        grid_sols = [tr.solutions[i] for i in np.flatnonzero(tr.on_grid)]
        for k, sol in enumerate(grid_sols):
            tracked[start + direction * k] = sol
        if tr.row_index.size:
            n_r = min(n_r, float(tr.row_index[:, [backward, forward]].min()))
            n_c = min(n_c, float(tr.column_index[:, [backward, forward]].min()))
        refinements += int(tr.refinements)
    out = {"x": float(task["x"]), "sigma_backward": [], "sigma_forward": [], "f_backward_hz": [],
           "f_forward_hz": [], "sigma_max": [], "model": m0.name, "n_dof": int(n),
           "min_row_index": n_r, "min_column_index": n_c, "refinements": refinements,
           "identified_at": float(ys[start])}
    for iy, yv in enumerate(ys):
        sol = tracked[iy]
        lam_all = solve_full(float(yv))[2].eigenvalues
        lb, lf = sol.eigenvalues[backward], sol.eigenvalues[forward]
        out["sigma_backward"].append(float(lb.real))
        out["sigma_forward"].append(float(lf.real))
        out["f_backward_hz"].append(float(abs(lb.imag)) / (2 * np.pi))
        out["f_forward_hz"].append(float(abs(lf.imag)) / (2 * np.pi))
        out["sigma_max"].append(float(np.max(lam_all.real)))
    return out


def _crossings(y: np.ndarray, s: np.ndarray, tol: float = STABILITY_TOL_1_S) -> list[float]:
    """y values where s crosses the stability threshold ``tol`` (linear interpolation), in order."""
    out = []
    s = np.asarray(s, dtype=float) - tol
    for i in range(len(y) - 1):
        a, b = s[i], s[i + 1]
        if (a <= 0) != (b <= 0):
            out.append(float(y[i] + (y[i + 1] - y[i]) * (-a) / (b - a)) if b != a else float(y[i]))
    return out


def _run_columns(tasks: list[dict], jobs: int | None) -> list[dict]:
    jobs = jobs or os.cpu_count() or 1
    if jobs <= 1 or len(tasks) <= 1:
        return [map_column(t) for t in tasks]
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    # one BLAS thread per worker: the eigenproblems are small, threads would only fight for cores.
    # 'spawn' so that the workers load numpy after the variable is set.
    saved = {k: os.environ.get(k) for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")}
    for k in saved:
        os.environ[k] = "1"
    try:
        with ProcessPoolExecutor(max_workers=min(jobs, len(tasks)), mp_context=mp.get_context("spawn")) as ex:
            return list(ex.map(map_column, tasks))
    finally:
        for k, val in saved.items():
            if val is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = val


def compute_map(raw: dict, source: str, overrides: list[str], x_keys, xs, y_keys, ys, v: float, rpm: float,
                rigid: bool = False, aero: bool = True, jobs: int | None = None) -> dict:
    """The stability map as a JSON-ready dict (arrays indexed [iy][ix])."""
    tasks = [{"raw": raw, "source": source, "overrides": list(overrides), "x_keys": list(x_keys), "x": float(x),
              "y_keys": list(y_keys), "y": [float(y) for y in ys], "v": float(v), "rpm": float(rpm),
              "rigid": bool(rigid), "aero": bool(aero)} for x in xs]
    cols = _run_columns(tasks, jobs)
    ys = np.asarray(ys, dtype=float)

    def grid(name):
        return [[cols[ix][name][iy] for ix in range(len(cols))] for iy in range(len(ys))]

    sig_b, sig_f = np.array(grid("sigma_backward")), np.array(grid("sigma_forward"))
    sig_w = np.maximum(sig_b, sig_f)
    sig_all = np.array(grid("sigma_max"))
    boundary = [{"x": float(xs[ix]), "y_whirl": _crossings(ys, sig_w[:, ix]), "y_any_mode": _crossings(ys, sig_all[:, ix])}
                for ix in range(len(xs))]
    return {
        "x_key": ",".join(x_keys), "x": [float(x) for x in xs], "y_key": ",".join(y_keys), "y": [float(y) for y in ys],
        "v_m_s": float(v), "rotor_speed_rpm": float(rpm), "model": cols[0]["model"], "n_dof": cols[0]["n_dof"],
        "aero": bool(aero),
        "sigma_whirl_1_s": sig_w.tolist(), "sigma_backward_1_s": sig_b.tolist(), "sigma_forward_1_s": sig_f.tolist(),
        "sigma_any_mode_1_s": sig_all.tolist(),
        "f_backward_hz": grid("f_backward_hz"), "f_forward_hz": grid("f_forward_hz"),
        "stability_tolerance_1_s": STABILITY_TOL_1_S,
        "unstable_whirl": (sig_w > STABILITY_TOL_1_S).tolist(), "unstable_any_mode": (sig_all > STABILITY_TOL_1_S).tolist(),
        "boundary": boundary,
        "tracking": {"min_row_index": min(c["min_row_index"] for c in cols),
                     "min_column_index": min(c["min_column_index"] for c in cols),
                     "refinements": sum(c["refinements"] for c in cols)},
    }


def plot_map(result: dict, directory: str, title: str = "") -> list:
    """PNG of the whirl-mode map with the zero contour (and the any-mode boundary, dashed)."""
    from pathlib import Path

    from ..plotting import figure

    x, y = np.array(result["x"]), np.array(result["y"])
    sw, sa = np.array(result["sigma_whirl_1_s"]), np.array(result["sigma_any_mode_1_s"])
    fig, ax = figure(figsize=(6.4, 4.8))
    lim = float(np.nanmax(np.abs(sw))) or 1.0
    mesh = ax.pcolormesh(x, y, sw, shading="nearest", cmap="RdBu_r", vmin=-lim, vmax=lim)
    fig.colorbar(mesh, ax=ax, label="largest real part of the whirl modes [1/s]")
    if x.size > 1 and y.size > 1:
        tol = STABILITY_TOL_1_S
        if np.nanmin(sw) < tol < np.nanmax(sw):
            ax.contour(x, y, sw, levels=[tol], colors="k", linewidths=1.5)
        if np.nanmin(sa) < tol < np.nanmax(sa):
            ax.contour(x, y, sa, levels=[tol], colors="k", linewidths=1.0, linestyles="--")
    ax.set_xlabel(result["x_key"])
    ax.set_ylabel(result["y_key"])
    ax.set_title((title + ": " if title else "") + f"V = {result['v_m_s']:g} m/s, {result['rotor_speed_rpm']:g} rpm "
                 f"({result['model']}{'' if result['aero'] else ', no aero'})\nsolid: whirl boundary, dashed: any mode",
                 fontsize=9)
    path = Path(directory) / "stability_map.png"
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130, bbox_inches="tight")
    import matplotlib.pyplot as plt

    plt.close(fig)
    return [path]


def run(args) -> int:
    if args.plot:
        output_dir(args.plot, "--plot")
    x_keys, xs = _values(args.x, "--x", args.log_x)
    y_keys, ys = _values(args.y, "--y", args.log_y)
    path = config_path(args.config)
    raw = load_yaml(path)
    # validate every key once, in this process, with a clear message
    rig = load_rig(path, list(args.overrides) + _set(x_keys, xs[0]) + _set(y_keys, ys[0]))
    for x in xs[1:]:                      # every value in range, before the work (not in a worker)
        rig_from_dict(raw, str(path), list(args.overrides) + _set(x_keys, x) + _set(y_keys, ys[0]))
    for y in ys[1:]:
        rig_from_dict(raw, str(path), list(args.overrides) + _set(x_keys, xs[0]) + _set(y_keys, y))
    v = rig.operating.free_stream_max_m_s if args.v is None else args.v
    if not (math.isfinite(v) and v >= 0):
        raise ConfigError("--v", "v", "an airspeed >= 0 in m/s", v)
    rpm = rotor_speed_option(rig, args.rpm)
    out = compute_map(raw, str(path), list(args.overrides), x_keys, xs, y_keys, ys, v, rpm,
                      rigid=args.rigid_blades, aero=not args.no_aero, jobs=args.jobs)
    files = plot_map(out, args.plot, title=rig.name) if args.plot else []
    if args.json:
        print(json.dumps(out, indent=1))
        return 0
    print(f"stability map of {rig.name}: {out['model']} model, V = {v:g} m/s, {rpm:g} rpm"
          f"{'' if out['aero'] else ', no aerodynamics'}")
    print(f"x = {out['x_key']}, y = {out['y_key']}; '+' unstable whirl mode, '*' unstable other mode, '.' stable")
    sw = np.array(out["sigma_whirl_1_s"])
    sa = np.array(out["sigma_any_mode_1_s"])
    for iy in range(len(ys) - 1, -1, -1):
        tol = STABILITY_TOL_1_S
        row = "".join("+" if sw[iy, ix] > tol else ("*" if sa[iy, ix] > tol else ".") for ix in range(len(xs)))
        print(f"{ys[iy]:12.5g} | {row}")
    print(f"{'':12} +-{'-' * len(xs)}")
    print(f"{'':14}x from {xs[0]:g} to {xs[-1]:g}")
    print("boundary (whirl modes):")
    for ix, b in enumerate(out["boundary"]):
        col = sw[:, ix]
        none = ("unstable over the whole y range" if np.all(col > STABILITY_TOL_1_S)
                else "stable over the whole y range" if np.all(col <= STABILITY_TOL_1_S) else "none in range")
        print(f"  x = {b['x']:<12.5g} y = " + (", ".join(f"{c:.5g}" for c in b["y_whirl"]) or none))
    if files:
        print("figures: " + ", ".join(str(f) for f in files))
    return 0
