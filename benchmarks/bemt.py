"""Benchmark: one BEMT solve (``solve_bemt``, vectorised Ning/Chandrupatla) at the whirl model's 48
Gauss stations, against a per-station scalar ``scipy.optimize.brentq`` on the same residual and
brackets, measured in the same run. Prints one JSON object; the figure of merit is the ratio.

    python benchmarks/bemt.py [--config flexible_pylon] [--repeat 20]
"""

from __future__ import annotations

import argparse
import json
import math
import time

import numpy as np
from scipy.optimize import brentq


def best_of(fn, repeat):
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", default="flexible_pylon")
    ap.add_argument("--repeat", type=int, default=20)
    ap.add_argument("--speed", type=float, default=9.0, help="airspeed in m/s")
    args = ap.parse_args(argv)

    from whirlrig.predictions import bemt
    from whirlrig.predictions.geometry import gauss_stations, rotor_from_rig
    from whirlrig.base.config import load_rig

    rig = load_rig(args.config)
    rotor = rotor_from_rig(rig)
    opts = bemt.options_from_rig(rig)
    omega = float(rig.operating.rotor_speed_rpm) * 2 * math.pi / 60
    op = bemt.operating_point_from_rig(rig, args.speed, omega)
    r, _ = gauss_stations(rotor.r_root_m, rotor.radius_m, 48)
    t_vec = best_of(lambda: bemt.solve_bemt(rotor, op, r, **opts), args.repeat)

    # baseline: the same residual, one station at a time, scalar brentq on a 24-point bracket search
    res = bemt.solve_bemt(rotor, op, r, **opts)
    R = rotor.radius_m
    sel = (r >= opts["r_min_fraction"] * R) & (r <= opts["r_max_fraction"] * R)
    st = bemt._Stations(r, rotor.chord(r), rotor.twist_at(r, op.v_m_s, omega), rotor.n_blades, R, rotor.r_root_m,
                        op.v_m_s, omega, rotor.airfoil, opts["tip_loss"], opts["hub_loss"])
    st.re = res.inflow.reynolds
    st.cc = np.ones_like(r)
    idx = np.nonzero(sel)[0]
    grid = np.linspace(1e-6, math.pi / 2, 24)

    def scalar():
        out = []
        for i in idx:
            f = lambda p, i=i: float(st.residual(np.array([p]), np.array([i]))[0])
            fg = [f(p) for p in grid]
            k = next(j for j in range(23) if fg[j] * fg[j + 1] <= 0)
            out.append(brentq(f, grid[k], grid[k + 1], xtol=1e-12))
        return out

    t_scalar = best_of(scalar, max(3, args.repeat // 5))
    phi_s = np.array(scalar())
    phi_v, ok = bemt._solve_phi(st, idx)
    print(json.dumps({
        "config": args.config, "airspeed_m_s": args.speed, "stations": int(len(r)), "bemt_stations": int(len(idx)),
        "solve_bemt_ms": round(1e3 * t_vec, 3),
        "baseline_scalar_brentq_one_pass_ms": round(1e3 * t_scalar, 3),
        "ratio_baseline_over_solve": round(t_scalar / t_vec, 2),
        "max_phi_difference_rad": float(np.max(np.abs(phi_v - phi_s))),
        "note": "solve_bemt does two passes (Reynolds number update) and all loads; the baseline one pass of phi only",
    }))


if __name__ == "__main__":
    main()
