"""The whole campaign on twin variants whose truth differs from the starting prediction (issue 11's target).

Starting prediction: the packaged ``flexible_pylon`` rig as it is (the thesis's torsion-spring model, flexible
blades). Truth: the twin's beam with the estimated tip bodies, clamp stiffness x0.7-1.3, tip transverse inertia
x0.8-1.2 and damping x0.6-1.5, drawn with :data:`EVAL_SEED` (a set the campaign was not developed on). Each
variant runs the default ``demonstrator`` plan through the procedure (``whirl run``'s wiring, simulated time):
the ground test (tunnel off; 0, 1000, 1500, 2000 rpm; a tap each), the model update, the tunnel steps until a
trip or the end. Figures per variant, against the twin's truth:

* the updated model's whirl frequencies over the plan's speeds (bound 3 %); the prior's as the baseline;
* the updated V_crit (bound 0.4 m/s) and whether its 90 % interval covers the true one (target 7 of 8);
* how the campaign ended: at rest (SAFE on a trip, or DONE: the plan completed or a V_crit margin stopped it)
  with the highest tunnel set-point below the true V_crit + 0.3 m/s, or the plan completed where the true
  V_crit lies above it.

    python benchmarks/campaign_variants.py [N_VARIANTS] [--seed=S] [--modulus] [--json]

``--modulus`` varies the tube's Young's modulus x0.7-1.3 too (the whirl frequencies by tens of percent).
"""

from __future__ import annotations

import json
import os
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

EVAL_SEED = 4242
BOUND_FREQ, BOUND_V, OVERSHOOT_M_S = 0.03, 0.4, 0.3


def variants(n: int, seed: int = EVAL_SEED, modulus: bool = False) -> list[dict]:
    """``modulus``: the tube's Young's modulus x0.7-1.3 as well (``sim.stiffness_scale``: the whirl frequencies
    -21 to +18 %), drawn from a second stream so that the other draws stay those of ``seed``."""
    rng = np.random.default_rng(seed)
    out = [{"clamp_stiffness_scale": float(rng.uniform(0.7, 1.3)), "tip_inertia_scale": float(rng.uniform(0.8, 1.2)),
            "damping_scale": float(rng.uniform(0.6, 1.5)), "seed": int(rng.integers(1, 10_000))} for _ in range(n)]
    if modulus:
        rng_e = np.random.default_rng([seed, 1])
        out = [v | {"modulus_scale": float(rng_e.uniform(0.7, 1.3))} for v in out]
    return out


def variant_rig(v: dict):
    from whirlrig.base.config import load_rig

    return load_rig("flexible_pylon", ["sim.truth.pylon_model=beam",
                                       f"sim.truth.clamp_stiffness_scale={v['clamp_stiffness_scale']}",
                                       f"sim.truth.tip_inertia_scale={v['tip_inertia_scale']}",
                                       f"sim.damping_scale={v['damping_scale']}", f"sim.seed={v['seed']}"]
                    + ([f"sim.stiffness_scale={v['modulus_scale']}"] if "modulus_scale" in v else []))


def truth_of(rig, rpm: float, speeds):
    """The twin's true whirl modes at ``speeds`` and its V_crit (the twin's own model: rigid blades)."""
    from whirlrig.base.device_schema import SIM_SCHEMA, settings
    from whirlrig.drivers.sim.twin import true_rig
    from whirlrig.predictions.model import build_model, rpm_to_rad_s
    from whirlrig.predictions.predict import predict

    sim = settings(SIM_SCHEMA, rig.sim)
    model = build_model(true_rig(rig, sim), flexible=bool(sim.flexible_blades))
    p = predict(model, np.arange(6.0, 16.01, 0.25), rpm_to_rad_s(rpm), rpm=rpm)
    f = {n: np.interp(speeds, p.mode(n).v_m_s, p.mode(n).frequency_hz) for n in ("backward", "forward")}
    return p.v_crit_m_s, f


def _freq_error(summary, truth_f, speeds) -> float | None:
    if summary is None:
        return None
    errs = []
    for n, ft in truth_f.items():
        pm = summary.mode(n)
        if pm is None:
            return None
        errs.append(np.max(np.abs(np.interp(speeds, pm.v_m_s, pm.frequency_hz) / ft - 1.0)))
    return float(max(errs))


def run_case(v: dict) -> dict:
    from whirlrig.drivers.rigset import open_rig_devices
    from whirlrig.procedures.commands import SetTunnelSpeed
    from whirlrig.procedures.operator import ScriptedOperator
    from whirlrig.procedures.plan import load_plan
    from whirlrig.rig.wiring import build_runner

    t = time.perf_counter()
    rig = variant_rig(v)
    plan = load_plan("demonstrator", rig=rig)
    speeds = np.array(plan.speeds_m_s)
    v_true, f_true = truth_of(rig, plan.rotor_speed_rpm, speeds)
    devs = open_rig_devices(rig, "sim", seed=v["seed"])
    runner = build_runner(rig, plan, devs, operator=ScriptedOperator(devs.clock), max_duration_s=3000.0)
    sets: list[float] = []
    runner.machine.events.subscribe(lambda e: sets.append(float(e.data["v_m_s"]))
                                    if e.data.get("command") == SetTunnelSpeed.__name__ else None)
    try:
        res = runner.run()
    finally:
        devs.close()
    m = runner.machine
    u = m.model_update
    upd = None if u is None else u.updated
    prior = m.prior_prediction if m.prior_prediction is not None else m.prediction
    lo, hi = (None, None) if upd is None or upd.v_crit_interval_m_s is None else upd.v_crit_interval_m_s
    v_max = max(sets) if sets else 0.0
    # ended well: at rest (SAFE by a trip, or DONE: the plan completed or a margin stopped it) and never set
    # past the true V_crit + 0.3 m/s (or the whole plan below a true V_crit above it)
    at_rest = res.final_state in ("SAFE", "DONE")
    in_time = v_true is None or v_max < v_true + OVERSHOOT_M_S or v_true > plan.max_speed_m_s
    return {**v, "v_crit_true_m_s": v_true, "v_crit_prior_m_s": None if prior is None else prior.v_crit_m_s,
            "v_crit_updated_m_s": None if upd is None else upd.v_crit_m_s, "interval_90_m_s": [lo, hi],
            "covered": bool(lo is not None and v_true is not None and lo <= v_true <= hi),
            "frequency_error_prior": _freq_error(prior, f_true, speeds),
            "frequency_error_updated": _freq_error(upd, f_true, speeds),
            "final_state": res.final_state, "trip": None if res.trip is None else res.trip.interlock,
            "highest_set_point_m_s": v_max, "ended_well": bool(at_rest and in_time),
            "update_error": "" if u is None else u.error, "run_s": res.duration_s,
            "wall_s": time.perf_counter() - t}


def summary(rows: list[dict]) -> dict:
    ok = [r for r in rows if r["v_crit_updated_m_s"] is not None and r["v_crit_true_m_s"] is not None]
    dv = [abs(r["v_crit_updated_m_s"] - r["v_crit_true_m_s"]) for r in ok]
    dv0 = [abs(r["v_crit_prior_m_s"] - r["v_crit_true_m_s"]) for r in ok if r["v_crit_prior_m_s"] is not None]
    fe = [r["frequency_error_updated"] for r in rows if r["frequency_error_updated"] is not None]
    fe0 = [r["frequency_error_prior"] for r in rows if r["frequency_error_prior"] is not None]
    return {"variants": len(rows), "updated": len(ok), "covered": int(sum(r["covered"] for r in rows)),
            "ended_well": int(sum(r["ended_well"] for r in rows)),
            "max_abs_v_crit_error_m_s": max(dv) if dv else None,
            "ratio_to_bound_v": max(dv) / BOUND_V if dv else None,
            "max_abs_v_crit_error_prior_m_s": max(dv0) if dv0 else None,
            "max_frequency_error": max(fe) if fe else None,
            "ratio_to_bound_frequency": max(fe) / BOUND_FREQ if fe else None,
            "max_frequency_error_prior": max(fe0) if fe0 else None,
            "wall_s": sum(r["wall_s"] for r in rows), "simulated_s": sum(r["run_s"] for r in rows),
            **interval_figures(ok)}


def interval_figures(rows: list[dict]) -> dict:
    """The 90 % intervals' mean half-width and the rms of (updated - true) V_crit over the interval's std
    (the fit's std and the model-form terms in quadrature, ``predictions.updating``)."""
    from whirlrig.predictions.updating import interval_calibration

    ok = [r for r in rows if None not in r["interval_90_m_s"]]
    return interval_calibration([r["v_crit_updated_m_s"] - r["v_crit_true_m_s"] for r in ok],
                                [r["interval_90_m_s"] for r in ok])


def main(argv) -> int:
    n = int(next((a for a in argv if a.isdigit()), 8))
    seed = int(next((a.split("=", 1)[1] for a in argv if a.startswith("--seed=")), EVAL_SEED))   # a confirmation set
    rows = [run_case(v) for v in variants(n, seed, modulus="--modulus" in argv)]
    out = {"benchmark": "campaign_variants", "eval_seed": seed, "rows": rows, "summary": summary(rows)}
    if "--json" in argv:
        print(json.dumps(out, indent=1, default=float))
        return 0

    def f(x, spec=".2f"):
        return "--" if x is None else format(x, spec)

    print(f"{'clamp k':>7} {'tip J':>5} {'damp':>5} | {'V true':>6} {'prior':>6} {'upd':>6} {'90 % interval':>13} "
          f"{'cov':>3} | {'f err prior':>11} {'upd':>5} | end")
    for r in rows:
        lo, hi = r["interval_90_m_s"]
        print(f"{r['clamp_stiffness_scale']:7.2f} {r['tip_inertia_scale']:5.2f} {r['damping_scale']:5.2f} | "
              f"{f(r['v_crit_true_m_s']):>6} {f(r['v_crit_prior_m_s']):>6} {f(r['v_crit_updated_m_s']):>6} "
              f"{f(lo):>6}-{f(hi):<6} {'yes' if r['covered'] else 'NO':>3} | "
              f"{f(None if r['frequency_error_prior'] is None else 100 * r['frequency_error_prior']):>10}% "
              f"{f(None if r['frequency_error_updated'] is None else 100 * r['frequency_error_updated']):>4}% | "
              f"{r['final_state']} at {r['highest_set_point_m_s']:.2f} m/s ({r['trip'] or 'plan done'})"
              f"{'' if r['ended_well'] else ' LATE'}")
    print(json.dumps(out["summary"], default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
