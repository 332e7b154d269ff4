"""Benchmark: a 7-13 m/s prediction sweep at 0.1 m/s with mode tracking, against the cost of the
eigen-decompositions alone (the same number of left+right decompositions of a state matrix of the
same size, measured in the same run). Prints one JSON object; the figure of merit is the ratio.

    python benchmarks/predict_sweep.py [--config flexible_pylon] [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import os
import time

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


def bench(config: str, flexible: bool | None, repeat: int) -> dict:
    from whirlrig.predictions.model import build_model, rpm_to_rad_s
    from whirlrig.predictions.predict import predict
    from whirlrig.base.config import load_rig

    rig = load_rig(config)
    grid = np.round(np.arange(7.0, 13.0 + 1e-9, 0.1), 10)
    omega = rpm_to_rad_s(rig.operating.rotor_speed_rpm)
    t_build, model = best_of(lambda: build_model(rig, flexible=flexible), 1)
    t_sweep, pred = best_of(lambda: predict(model, grid, omega), repeat)
    n_state = 2 * model.n_dof
    n_solves = len(pred.tracking_params)
    A = model.state_space(10.0, omega).A

    def eig_only():
        for _ in range(n_solves):
            sla.eig(A, left=True, right=True)

    t_eig, _ = best_of(eig_only, repeat)
    return {
        "config": config, "model": pred.model, "n_dof": model.n_dof, "state_size": n_state,
        "speeds": len(grid), "eigen_solves": n_solves, "refinements": pred.refinements,
        "build_s": t_build, "sweep_s": t_sweep, "eig_only_s": t_eig, "ratio_sweep_to_eig": t_sweep / t_eig,
        "v_crit_m_s": pred.v_crit_m_s,
    }


def flexible_breakdown(config: str, repeat: int) -> dict:
    """Per-speed cost of the flexible model, split into its steps (mean over the 61 speeds, best of
    ``repeat``): BEMT inflow, blade aerodynamic matrices + MBC + state matrix, and one left+right
    eigen-decomposition. The structural matrices are built once per rig and cached per rotor speed."""
    from whirlrig.predictions.model import build_model, rpm_to_rad_s
    from whirlrig.base.config import load_rig

    rig = load_rig(config)
    omega = rpm_to_rad_s(rig.operating.rotor_speed_rpm)
    grid = np.round(np.arange(7.0, 13.0 + 1e-9, 0.1), 10)
    t_build, model = best_of(lambda: build_model(rig, flexible=True), 1)
    core = model.core
    t_struct, _ = best_of(lambda: (core._cache.clear(), core.structural(omega)), repeat)
    inflows = [core.inflow_fn(v, omega) for v in grid]
    t_bemt, _ = best_of(lambda: [core.inflow_fn(v, omega) for v in grid], repeat)
    t_aero, _ = best_of(lambda: [core.aero(v, omega, inf) for v, inf in zip(grid, inflows)], repeat)
    from whirlrig.predictions.eigen import SecondOrder, state_matrix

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
            "per_speed_ms": {"bemt": 1e3 * t_bemt / n, "aero_matrices_and_mbc": 1e3 * t_aero / n,
                             "aero_mbc_and_state_matrix": 1e3 * t_assemble / n, "eig_left_right": 1e3 * t_eig / n},
            "blas_threads_env": {k: os.environ.get(k) for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")}}


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--config", default="flexible_pylon")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--rigid-only", action="store_true")
    args = ap.parse_args()
    out = {"rigid": bench(args.config, False, args.repeat)}
    if not args.rigid_only:
        try:
            out["flexible"] = bench(args.config, True, args.repeat)
            out["flexible"]["breakdown"] = flexible_breakdown(args.config, args.repeat)
        except Exception as err:  # the flexible model may be unavailable in a partial checkout
            out["flexible"] = {"error": f"{type(err).__name__}: {err}"}
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
