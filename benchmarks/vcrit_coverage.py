"""Coverage of the extrapolated V_crit's 90 % interval on twin variants (issue 10's target: >= 17 of 20).

Each variant is the demonstrator's rig with a ``sim:`` truth the analysis does not know (pylon
stiffness 0.9-1.1 and damping 0.6-1.5 times nominal, turbulence 1-4 times Table 5.1's, its own
seed). The campaign is scripted on the twin like ``whirl run --backend sim`` runs it
(``tests/analysis/twin_campaign.py``: 7 m/s up in 0.5 m/s steps, the plan's tap and 30 s dwell,
stop at the first step identified at or below 0.2 % damping), each window identified and V_crit
extrapolated model-informed with the nominal model's curve. The truth is the eigen-analysis of
the twin's truth model. The baseline is the straight-line decay-rate trend on the same steps.

    python benchmarks/vcrit_coverage.py [--variants N] [--seed S] [--settle fixed|plan]

``--settle plan`` taps each step once the tunnel has settled as the demonstrator plan settles it
(``twin_campaign.windows``); the default ``fixed`` taps 8 s after the setpoint, as every study in the
README so far.

Prints one JSON object: per variant the truth, the estimate and interval, covered or not, the
error; the coverage, the median error, the same for the straight line and for Zimmerman-Weissenburger.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "analysis"))

import numpy as np  # noqa: E402

import twin_campaign as tc  # noqa: E402

#: the variants of the coverage study (the slow test uses the same); development used seed 7
STUDY_SEED = 2024


def _fit(t):
    return None if t is None else {"v_crit_m_s": t.v_crit_m_s, "interval_m_s": [x if math.isfinite(x) else None
                                                                                for x in t.interval_m_s]}


def study(n: int, seed: int = STUDY_SEED, settle: str = "fixed") -> dict:
    from whirlrig.base.config import load_rig

    base = load_rig("flexible_pylon")
    pred = tc.nominal_prediction(base)
    rows = []
    for v in tc.variants(n, seed):
        t0 = time.perf_counter()
        r = tc.run_campaign(base, v, pred, settle=settle)
        ex = r.final

        def cov(t):
            return t is not None and t.v_crit_m_s is not None and t.interval_m_s[0] <= r.v_crit_true <= t.interval_m_s[1]

        rows.append({
            "stiffness_scale": v.stiffness_scale, "damping_scale": v.damping_scale, "turbulence_scale": v.turbulence_scale,
            "seed": v.seed, "v_crit_true_m_s": r.v_crit_true, "steps": len(r.steps),
            "last_step_m_s": r.steps[-1].speed_m_s if r.steps else None,
            "stopped_on_oscillation": r.stopped_on_oscillation,
            "v_crit_m_s": None if ex is None else ex.v_crit_m_s,
            "interval_m_s": None if ex is None else [x if math.isfinite(x) else None for x in ex.interval_m_s],
            "covered": r.covered, "error_m_s": r.error_m_s, "note": "" if ex is None or ex.model_informed is None
            else ex.model_informed.note, "straight_line": _fit(None if ex is None else ex.decay_rate),
            "straight_line_covered": cov(None if ex is None else ex.decay_rate),
            "zimmerman_weissenburger": _fit(None if ex is None else ex.flutter_margin),
            "zw_covered": cov(None if ex is None else ex.flutter_margin),
            "margin_agrees": None if ex is None else ex.margin_agrees, "seconds": time.perf_counter() - t0})
    err = np.array([x["error_m_s"] for x in rows], float)
    line = np.array([(x["straight_line"] or {}).get("v_crit_m_s") or math.nan for x in rows], float) - \
        np.array([x["v_crit_true_m_s"] for x in rows])
    return {"variants": rows, "n": len(rows), "covered": sum(x["covered"] for x in rows),
            "median_abs_error_m_s": float(np.nanmedian(np.abs(err))), "max_abs_error_m_s": float(np.nanmax(np.abs(err))),
            "straight_line_covered": sum(x["straight_line_covered"] for x in rows),
            "straight_line_median_abs_error_m_s": float(np.nanmedian(np.abs(line))),
            "zw_covered": sum(x["zw_covered"] for x in rows)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variants", type=int, default=20)
    ap.add_argument("--seed", type=int, default=STUDY_SEED)
    ap.add_argument("--settle", choices=("fixed", "plan"), default="fixed",
                    help="tap 8 s after each setpoint (the study's history) or settle as the plan does")
    args = ap.parse_args()
    print(json.dumps(study(args.variants, args.seed, args.settle), indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
