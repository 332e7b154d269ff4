"""``whirl map``: stability map over two rig parameters at one airspeed (thesis Section 3.1.12,
Figures 3.9, B.1-B.10, 4.27), on all cores or a Dask cluster.

For each value of ``--x`` (one task per value, a column) the model is evaluated over the ``--y``
values at the airspeed ``--v``; the two whirl modes are identified and tracked along ``--y``
(:func:`whirlrig.rig.studies.points.map_column`). The map value is the largest real part of the
tracked whirl modes; the largest real part of *all* modes is reported too (a blade-mode or
ground-resonance instability need not be a whirl mode). The stable/unstable boundary is where the
map value crosses zero (in practice the small threshold ``STABILITY_TOL_1_S``, so that undamped
marginal systems do not flicker on round-off) along ``--y``, by linear interpolation between grid
points. Every point is predicted from its own rig: a rotor speed (``operating.rotor_speed_rpm``) on
an axis is that point's rotor speed.

A key may name several rig values joined by commas, set to the same number, e.g.
``--y pylon.stiffness_pitch_Nm_rad,pylon.stiffness_yaw_Nm_rad=1e5:4e6:25`` for K_theta = K_psi.
"""

from __future__ import annotations

import json

import numpy as np

from ._common import add_executor_arguments, add_rig_arguments, run_study, study_exit_code

__all__ = ["configure", "run", "compute_map", "plot_map", "STABILITY_TOL_1_S"]

#: see :data:`whirlrig.rig.studies.run.STABILITY_TOL_1_S`
STABILITY_TOL_1_S = 1e-7


def configure(p):
    p.description = ("Stability map of the whirl modes over two rig parameters at one airspeed: the largest "
                     "real part of the tracked whirl modes and the stable/unstable boundary. Any rig keys, the "
                     "rotor speed included. Each --x value runs in its own worker process (all cores, or a Dask "
                     "cluster).")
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
    add_executor_arguments(p)
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    p.add_argument("--plot", metavar="DIR", help="write a PNG of the map with its boundary to DIR")


def compute_map(raw: dict, source: str, overrides: list[str], x_keys, xs, y_keys, ys, v: float | None,
                rpm: float | None, rigid: bool = False, aero: bool = True, jobs: int | None = None,
                cluster: str | None = None) -> dict:
    """The stability map as a JSON-ready dict (arrays indexed [iy][ix]), for a library caller.

    ``rpm`` is the base rig's rotor speed (None: the rig's); an axis on operating.rotor_speed_rpm wins."""
    from ..studies import ModelOptions, Parameter, RigBase, StabilityMap, make_executor, map_result, run_points

    base_ov = list(overrides) + ([] if rpm is None else [f"operating.rotor_speed_rpm={float(rpm)!r}"])
    study = StabilityMap(RigBase(raw, source, tuple(base_ov)), Parameter(tuple(x_keys), tuple(map(float, xs))),
                         Parameter(tuple(y_keys), tuple(map(float, ys))), None if v is None else float(v),
                         ModelOptions(rigid_blades=bool(rigid), aero=None if aero else False))
    study.check()
    run_ = run_points(study, make_executor(jobs, cluster, points=len(xs)))
    missing = {**run_.errors, **run_.lost}
    if missing:
        i, err = next(iter(sorted(missing.items())))
        raise ValueError(f"map column x = {xs[i]:g} failed: {err}")
    return map_result(study, run_)


def plot_map(result: dict, directory: str, title: str = "") -> list:
    """PNG of the whirl-mode map with the zero contour (and the any-mode boundary, dashed)."""
    from pathlib import Path

    from ..plotting import figure

    x, y = np.array(result["x"]), np.array(result["y"])
    sw, sa = (np.array([[np.nan if c is None else c for c in row] for row in result[k]], dtype=float)
              for k in ("sigma_whirl_1_s", "sigma_any_mode_1_s"))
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
    v, rpm = result["v_m_s"], result["rotor_speed_rpm"]
    ax.set_title((title + ": " if title else "") + (f"V = {v:g} m/s, " if v is not None else "V per point, ")
                 + (f"{rpm:g} rpm " if rpm is not None else "rotor speed per point ") + f"({result['model']}{'' if result['aero'] else ', no aero'})\nsolid: whirl boundary, dashed: any mode",
                 fontsize=9)
    path = Path(directory) / "stability_map.png"
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130, bbox_inches="tight")
    import matplotlib.pyplot as plt

    plt.close(fig)
    return [path]


def run(args) -> int:
    from ..studies import Parameter, StabilityMap, map_result
    from .sweep import base_with_rpm
    from ._common import model_options
    from ._paths import output_dir

    if args.plot:
        output_dir(args.plot, "--plot")
    x = Parameter.from_spec(args.x, "--x", count=True, log=args.log_x)
    y = Parameter.from_spec(args.y, "--y", count=True, log=args.log_y)
    study = StabilityMap(base_with_rpm(args, x.keys + y.keys), x, y, args.v, model_options(args))
    study.check()                                  # every key validated once, here, with a clear message
    rig = study.base.rig()
    run_ = run_study(study, args, "map")
    out = map_result(study, run_)
    files = plot_map(out, args.plot, title=rig.name) if args.plot and run_.done else []
    if args.json:
        print(json.dumps(out, indent=1))
    else:
        _print(out, rig.name)
        if files:
            print("figures: " + ", ".join(str(f) for f in files))
    return study_exit_code(run_, "map", label=lambda i: f"{x.name}={x.values[i]:g}")


def _print(out: dict, name: str) -> None:
    v, rpm = out["v_m_s"], out["rotor_speed_rpm"]
    print(f"stability map of {name}: {out['model']} model, "
          + (f"V = {v:g} m/s" if v is not None else "V per point") + ", "
          + (f"{rpm:g} rpm" if rpm is not None else "rotor speed per point")
          + f"{'' if out['aero'] else ', no aerodynamics'}")
    print(f"x = {out['x_key']}, y = {out['y_key']}; '+' unstable whirl mode, '*' unstable other mode, '.' stable, "
          "' ' missing")
    nan = float("nan")
    sw = np.array([[nan if c is None else c for c in row] for row in out["sigma_whirl_1_s"]], dtype=float)
    sa = np.array([[nan if c is None else c for c in row] for row in out["sigma_any_mode_1_s"]], dtype=float)
    xs, ys, tol = out["x"], out["y"], STABILITY_TOL_1_S
    for iy in range(len(ys) - 1, -1, -1):
        row = "".join(" " if np.isnan(sw[iy, ix]) else "+" if sw[iy, ix] > tol else ("*" if sa[iy, ix] > tol else ".")
                      for ix in range(len(xs)))
        print(f"{ys[iy]:12.5g} | {row}")
    print(f"{'':12} +-{'-' * len(xs)}")
    print(f"{'':14}x from {xs[0]:g} to {xs[-1]:g}")
    print("boundary (whirl modes):")
    for ix, b in enumerate(out["boundary"]):
        col = sw[:, ix]
        none = ("missing" if np.all(np.isnan(col)) else "unstable over the whole y range" if np.all(col > tol)
                else "stable over the whole y range" if np.all(col <= tol) else "none in range")
        print(f"  x = {b['x']:<12.5g} y = " + (", ".join(f"{c:.5g}" for c in b["y_whirl"]) or none))
