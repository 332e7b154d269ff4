"""Model updating from a ground test on twin variants whose truth differs from the starting prediction.

Starting prediction: the packaged ``flexible_pylon`` rig with ``pylon.model: beam`` (estimated tip bodies).
Truth: the twin's beam with clamp stiffness x0.7-1.3, tip transverse inertia x0.8-1.2 and damping x0.6-1.5,
drawn with a fixed seed (an evaluation set the updating was not developed on). For each: a scripted ground
test (tunnel off; 0, 1000, 1500, 2000 rpm; one tap each), ``whirl calibrate``'s pipeline, and a comparison
with the truth: whirl frequencies over 7-13 m/s (bound 3 %), V_crit at 2000 rpm (bound 0.4 m/s), and whether
the updated V_crit's 90 % interval covers the true one (target: 7 of 8 or more).

    python benchmarks/model_updating.py [N_VARIANTS] [--json]
"""

from __future__ import annotations

import json
import math
import os
import sys
import tempfile
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

EVAL_SEED = 20261217
BOUND_FREQ, BOUND_V = 0.03, 0.4


def variants(n: int, seed: int = EVAL_SEED) -> list[dict]:
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        out.append({"clamp_stiffness_scale": float(rng.uniform(0.7, 1.3)), "tip_inertia_scale": float(rng.uniform(0.8, 1.2)),
                    "damping_scale": float(rng.uniform(0.6, 1.5)), "seed": int(rng.integers(1, 10_000))})
    return out


def variant_rig(v: dict):
    from whirlrig.base.config import load_rig

    return load_rig("flexible_pylon", ["pylon.model=beam", "sim.truth.pylon_model=beam",
                                       f"sim.truth.clamp_stiffness_scale={v['clamp_stiffness_scale']}",
                                       f"sim.truth.tip_inertia_scale={v['tip_inertia_scale']}",
                                       f"sim.damping_scale={v['damping_scale']}"])


def run_case(v: dict, workdir: str) -> dict:
    from whirlrig.rig.groundtest import update_on_twin

    t = time.perf_counter()
    row = update_on_twin(variant_rig(v), workdir, seed=v["seed"])
    row.update({k: v[k] for k in ("clamp_stiffness_scale", "tip_inertia_scale", "damping_scale")})
    row["wall_s"] = time.perf_counter() - t
    return row


def summary(rows: list[dict]) -> dict:
    dv = [abs(r["v_crit_updated_m_s"] - r["v_crit_true_m_s"]) for r in rows]
    return {"variants": len(rows), "covered": int(sum(bool(r["covered"]) for r in rows)),
            "max_abs_v_crit_error_m_s": max(dv), "ratio_to_bound_v": max(dv) / BOUND_V,
            "max_frequency_error": max(r["frequency_error_updated"] for r in rows),
            "ratio_to_bound_frequency": max(r["frequency_error_updated"] for r in rows) / BOUND_FREQ,
            "max_frequency_error_before": max(r["frequency_error_nominal"] for r in rows),
            "max_abs_v_crit_error_before_m_s": max(abs(r["v_crit_nominal_m_s"] - r["v_crit_true_m_s"]) for r in rows),
            **interval_figures(rows)}


def interval_figures(rows: list[dict]) -> dict:
    """The 90 % intervals' mean half-width and the rms of (updated - true) V_crit over their std (the std of
    the interval: the fit's and the model-form terms, in quadrature), and over the fit's std alone."""
    from whirlrig.predictions.updating import interval_calibration, interval_sigma

    ok = [r for r in rows if r.get("interval_90_m_s") and None not in r["interval_90_m_s"]
          and r["v_crit_updated_m_s"] is not None and r["v_crit_true_m_s"] is not None]
    if not ok:
        return {"mean_half_width_m_s": None, "error_over_std_rms": None, "error_over_fit_std_rms": None}
    err = np.array([r["v_crit_updated_m_s"] - r["v_crit_true_m_s"] for r in ok])
    forms = np.array([math.sqrt(sum(x * x for x in (r.get("v_crit_model_form_m_s") or {}).values())) for r in ok])
    fit = np.sqrt(np.maximum(np.array([interval_sigma(r["interval_90_m_s"]) for r in ok]) ** 2 - forms ** 2, 0.0))
    return {**interval_calibration(err, [r["interval_90_m_s"] for r in ok]),
            "error_over_fit_std_rms": float(np.sqrt(np.mean((err / fit) ** 2))) if np.all(fit > 0) else None,
            "mean_model_form_m_s": float(np.mean(forms))}


def main(argv) -> int:
    n = int(next((a for a in argv if a.isdigit()), 8))
    with tempfile.TemporaryDirectory() as d:
        rows = [run_case(v, d) for v in variants(n)]
    out = {"benchmark": "model_updating", "rows": rows, "summary": summary(rows)}
    if "--json" in argv:
        print(json.dumps(out, indent=1, default=float))
        return 0
    print(f"{'clamp k':>8} {'tip J':>6} {'damp':>5} | {'V true':>7} {'V before':>8} {'V after':>7} {'90 % interval':>15} "
          f"{'cov':>4} | {'f err before':>12} {'after':>6}")
    for r in rows:
        lo, hi = r["interval_90_m_s"]
        print(f"{r['clamp_stiffness_scale']:8.2f} {r['tip_inertia_scale']:6.2f} {r['damping_scale']:5.2f} | "
              f"{r['v_crit_true_m_s']:7.2f} {r['v_crit_nominal_m_s']:8.2f} {r['v_crit_updated_m_s']:7.2f} "
              f"{lo:7.2f}-{hi:<7.2f} {'yes' if r['covered'] else 'NO':>4} | {100 * r['frequency_error_nominal']:11.2f}% "
              f"{100 * r['frequency_error_updated']:5.2f}%")
    print(json.dumps(out["summary"], default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
