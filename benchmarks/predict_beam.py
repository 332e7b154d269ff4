"""Benchmark: the beam pylon model's 7-13 m/s sweep (61 speeds, tracking, V_crit) against its eigen-
decompositions alone, measured in the same run (issue 11: at most 3x). Both blade models; the thesis's
torsion spring beside it. The sweep loop itself is ``benchmarks/predict_sweep.py``'s (studies); this file
only adds the beam as a case.

    python benchmarks/predict_beam.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import os
import sys

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import scipy.linalg as sla  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from predict_sweep import best_of  # noqa: E402


def bench(overrides: list[str], flexible: bool, repeat: int) -> dict:
    from whirlrig.base.config import load_rig
    from whirlrig.predictions.model import build_model, rpm_to_rad_s
    from whirlrig.predictions.predict import predict

    rig = load_rig("flexible_pylon", overrides)
    grid = np.round(np.arange(7.0, 13.0 + 1e-9, 0.1), 10)
    omega = rpm_to_rad_s(rig.operating.rotor_speed_rpm)
    t_build, model = best_of(lambda: build_model(rig, flexible=flexible), 1)
    t_sweep, pred = best_of(lambda: predict(model, grid, omega), repeat)
    n_solves = len(pred.tracking_params)
    A = model.state_space(10.0, omega).A
    t_eig, _ = best_of(lambda: [sla.eig(A, left=True, right=True) for _ in range(n_solves)], repeat)
    return {"overrides": overrides, "flexible_blades": flexible, "n_dof": model.n_dof, "speeds": len(grid),
            "eigen_solves": n_solves, "refinements": pred.refinements, "build_s": t_build, "sweep_s": t_sweep,
            "eig_only_s": t_eig, "ratio_sweep_to_eig": t_sweep / t_eig, "v_crit_m_s": pred.v_crit_m_s}


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    out = {"beam_rigid_blades": bench(["pylon.model=beam"], False, args.repeat),
           "beam_flexible_blades": bench(["pylon.model=beam"], True, args.repeat),
           "torsion_spring_rigid_blades": bench([], False, args.repeat),
           "blas_threads_env": os.environ.get("OPENBLAS_NUM_THREADS")}
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
