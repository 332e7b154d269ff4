"""Benchmark: a 7-13 m/s prediction sweep at 0.1 m/s with mode tracking, against the cost of the
eigen-decompositions alone (the same number of left+right decompositions of a state matrix of the
same size, measured in the same run). Prints one JSON object; the figure of merit is the ratio
(target: at most 2).

The sweep is measured under both BLAS thread settings, each in its own process (the setting only
takes effect before numpy is imported): ``cli``, one BLAS thread per process as the ``whirl`` CLI
sets it (``OPENBLAS_NUM_THREADS=1`` unless the user set it), and ``blas_default``, the variables
removed so that BLAS uses every core. Run with ``--threads cli|blas_default`` for one setting only;
on its own the benchmark sets its threads as the CLI does.

    python benchmarks/predict_sweep.py [--config flexible_pylon] [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
if "--threads" not in sys.argv or "cli" in sys.argv:
    for _var in THREAD_VARIABLES:          # as whirlrig.rig.cli does, before numpy is imported
        os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402
import scipy.linalg as sla  # noqa: E402


def best_of(fn, repeat):
    best = np.inf
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def count_eigen_solves(model, grid, omega) -> int:
    """Eigendecompositions one sweep really makes: the grid, the tracker's refinements and the V_crit
    root-finding (counted by wrapping the solver ``predict`` calls, in an untimed run)."""
    import whirlrig.predictions.predict as P

    calls = []
    solver = P.eigen
    P.eigen = lambda A: calls.append(1) or solver(A)
    try:
        P.predict(model, grid, omega)
    finally:
        P.eigen = solver
    return len(calls)


def bench(config: str, flexible: bool | None, repeat: int) -> dict:
    from whirlrig.predictions.model import build_model, rpm_to_rad_s
    from whirlrig.predictions.predict import predict
    from whirlrig.base.config import load_rig

    rig = load_rig(config)
    grid = np.round(np.arange(7.0, 13.0 + 1e-9, 0.1), 10)
    omega = rpm_to_rad_s(rig.operating.rotor_speed_rpm)
    t_build, model = best_of(lambda: build_model(rig, flexible=flexible), 1)
    n_state = 2 * model.n_dof
    n_solves = count_eigen_solves(build_model(rig, flexible=flexible), grid, omega)
    A = model.state_space(10.0, omega).A

    def eig_only():
        for _ in range(n_solves):
            sla.eig(A, left=True, right=True)

    # sweep and baseline alternate (best of each), so that the load of a shared machine hits both alike;
    # each timed sweep on a freshly built model, as a user's `whirl predict` runs it (nothing remembered)
    t_sweep = t_eig = np.inf
    for _ in range(repeat):
        fresh = build_model(rig, flexible=flexible)
        t, pred = best_of(lambda: predict(fresh, grid, omega), 1)
        t_sweep = min(t_sweep, t)
        t_eig = min(t_eig, best_of(eig_only, 1)[0])
    return {
        "config": config, "model": pred.model, "n_dof": model.n_dof, "state_size": n_state,
        "speeds": len(grid), "eigen_solves": n_solves, "tracking_points": len(pred.tracking_params),
        "refinements": pred.refinements,
        "build_s": t_build, "sweep_s": t_sweep, "eig_only_s": t_eig, "ratio_sweep_to_eig": t_sweep / t_eig,
        "v_crit_m_s": pred.v_crit_m_s,
    }


def flexible_breakdown(config: str, repeat: int) -> dict:
    """Per-speed cost of the flexible model, split into its steps (mean over the 61 speeds, best of
    ``repeat``): BEMT inflow (all speeds at once, as a sweep solves it, and one speed at a time),
    blade aerodynamic matrices + MBC + state matrix, and one left+right eigen-decomposition. The
    structural matrices are built once per rig and cached per rotor speed."""
    from whirlrig.base.config import load_rig
    from whirlrig.predictions.bemt import InflowFunction
    from whirlrig.predictions.eigen import SecondOrder, state_matrix
    from whirlrig.predictions.model import build_model, rpm_to_rad_s

    rig = load_rig(config)
    omega = rpm_to_rad_s(rig.operating.rotor_speed_rpm)
    grid = np.round(np.arange(7.0, 13.0 + 1e-9, 0.1), 10)
    t_build, model = best_of(lambda: build_model(rig, flexible=True), 1)
    core = model.core
    t_struct, _ = best_of(lambda: (core._cache.clear(), core.structural(omega)), repeat)
    fn = core.inflow_fn

    def fresh():
        return InflowFunction(fn.rotor, fn.stations, fn.air, fn.options)

    t_bemt, _ = best_of(lambda: fresh().prefetch(grid, omega), repeat)
    t_bemt_one, _ = best_of(lambda: [fresh()(v, omega) for v in grid], repeat)
    inflows = [fn(v, omega) for v in grid]
    t_aero, _ = best_of(lambda: [core.aero(v, omega, inf) for v, inf in zip(grid, inflows)], repeat)
    M, C, K = core.structural(omega)

    def assemble():
        for v, inf in zip(grid, inflows):
            Ca, Ka, _ = core.aero(v, omega, inf)
            state_matrix(SecondOrder(M, C, K, Ca, Ka))

    t_assemble, _ = best_of(assemble, repeat)
    A = model.state_space(10.0, omega).A
    t_eig, _ = best_of(lambda: [sla.eig(A, left=True, right=True) for _ in grid], repeat)
    n = len(grid)
    return {"build_once_s": t_build, "structural_per_rotor_speed_s": t_struct,
            "per_speed_ms": {"bemt_all_speeds_at_once": 1e3 * t_bemt / n, "bemt_one_speed_at_a_time": 1e3 * t_bemt_one / n,
                             "aero_matrices_and_mbc": 1e3 * t_aero / n,
                             "aero_mbc_and_state_matrix": 1e3 * t_assemble / n, "eig_left_right": 1e3 * t_eig / n}}


def one_setting(config: str, repeat: int, rigid_only: bool) -> dict:
    out = {"blas_threads_env": {k: os.environ.get(k) for k in THREAD_VARIABLES},
           "rigid": bench(config, False, repeat)}
    if not rigid_only:
        try:
            out["flexible"] = bench(config, True, repeat)
            out["flexible"]["breakdown"] = flexible_breakdown(config, repeat)
        except Exception as err:  # the flexible model may be unavailable in a partial checkout
            out["flexible"] = {"error": f"{type(err).__name__}: {err}"}
    return out


def in_child(setting: str, argv: list[str]) -> dict:
    """Run this benchmark for one thread setting in a fresh process (BLAS reads the variables at import)."""
    env = dict(os.environ)
    for k in THREAD_VARIABLES:
        env.pop(k, None)
    if setting == "cli":
        env.update({k: "1" for k in THREAD_VARIABLES})
    proc = subprocess.run([sys.executable, __file__, "--threads", setting, *argv], env=env, check=True,
                          capture_output=True, text=True)
    return json.loads(proc.stdout)


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--config", default="flexible_pylon")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--rigid-only", action="store_true")
    ap.add_argument("--threads", choices=("cli", "blas_default"),
                    help="one thread setting in this process (default: both, each in its own process)")
    args = ap.parse_args()
    if args.threads:
        print(json.dumps(one_setting(args.config, args.repeat, args.rigid_only), indent=1))
        return
    argv = ["--config", args.config, "--repeat", str(args.repeat)] + (["--rigid-only"] if args.rigid_only else [])
    out = {"cpu_count": os.cpu_count(), "cli": in_child("cli", argv), "blas_default": in_child("blas_default", argv)}
    out["ratio_sweep_to_eig"] = {s: {m: out[s][m].get("ratio_sweep_to_eig") for m in ("rigid", "flexible") if m in out[s]}
                                 for s in ("cli", "blas_default")}
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
