"""Scatter of the free-decay estimators against the Cramer-Rao bound.

Many noisy free-decay records (30 s at 500 Hz, 20 dB SNR, two whirl modes,
1P/3P rotor lines, DC offset; the issue's test signal) for a few fixed
parameter sets; for each estimator and mode: the standard deviation of the
estimates over the records divided by the Cramer-Rao bound at the true
parameters and the true noise (the baseline measured in the same run), the
bias in units of the bound, and the time per record.

    python benchmarks/identification_crb.py [--records N] [--quick]

Prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from whirlrig.analysis.identify import identify
from whirlrig.analysis.signals import SyntheticMode, free_decay
from whirlrig.analysis.uncertainty import crb_damped_sinusoids

CASES = [
    # (backward f, zeta), (forward f, zeta, amplitude)
    ((1.8, 0.010), (3.6, 0.015, 0.6)),
    ((1.5, 0.004), (2.6, 0.008, 0.8)),
    ((2.2, 0.020), (4.5, 0.030, 0.5)),
    ((3.0, 0.006), (4.0, 0.012, 1.0)),
]

ESTIMATORS = {
    "era": dict(method="era"),                      # ERA + least-squares polish (the default)
    "era_raw": dict(method="era", refine=False),    # ERA alone (stabilization-cluster pole)
    "logdec": dict(method="logdec"),
}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--records", type=int, default=200, help="records in total (split over the cases)")
    ap.add_argument("--quick", action="store_true", help="40 records")
    args = ap.parse_args()
    n_total = 40 if args.quick else args.records
    per_case = max(4, n_total // len(CASES))
    out = {"records": per_case * len(CASES), "records_per_case": per_case, "snr_db": 20.0,
           "duration_s": 30.0, "fs_hz": 500.0, "estimators": {}, "cases": []}
    results = {name: {"zeta_ratio": [], "freq_ratio": [], "zeta_bias_crb": [], "time_s": [], "missed": 0}
               for name in ESTIMATORS}
    for ci, ((fb, zb), (ff, zf, af)) in enumerate(CASES):
        modes = (SyntheticMode(fb, zb, "backward", 1.0, 0.5, 20.0),
                 SyntheticMode(ff, zf, "forward", af, 0.5, 130.0))
        est = {name: [] for name in ESTIMATORS}
        crb = None
        for s in range(per_case):
            rec = free_decay(modes, seed=1000 * ci + s)
            if crb is None:
                crb = crb_damped_sinusoids(rec.t_s, [m.pole for m in modes], np.array(rec.modal_amplitudes),
                                           [rec.noise_std["pitch"], rec.noise_std["yaw"]])
            for name, kw in ESTIMATORS.items():
                t0 = time.perf_counter()
                res = identify(rec.t_s, rec.signals, **kw)
                results[name]["time_s"].append(time.perf_counter() - t0)
                row = []
                for m in modes:
                    c = [x for x in res.modes if abs(x.frequency_hz / m.frequency_hz - 1) < 0.02]
                    if not c:
                        results[name]["missed"] += 1
                        row.append((np.nan, np.nan))
                    else:
                        row.append((c[0].frequency_hz, c[0].damping_ratio))
                est[name].append(row)
        case = {"modes": [{"frequency_hz": m.frequency_hz, "damping_ratio": m.damping_ratio,
                           "crb_damping_ratio_std": crb[k].damping_ratio_std,
                           "crb_frequency_std_hz": crb[k].frequency_std_hz} for k, m in enumerate(modes)],
                "estimators": {}}
        for name in ESTIMATORS:
            a = np.array(est[name])  # (records, modes, 2)
            per_mode = []
            for k, m in enumerate(modes):
                f = a[:, k, 0]
                z = a[:, k, 1]
                ok = np.isfinite(z)
                if ok.sum() < 3:
                    per_mode.append(None)
                    continue
                zr = float(np.std(z[ok], ddof=1) / crb[k].damping_ratio_std)
                fr = float(np.std(f[ok], ddof=1) / crb[k].frequency_std_hz)
                zb_ = float((np.mean(z[ok]) - m.damping_ratio) / crb[k].damping_ratio_std)
                results[name]["zeta_ratio"].append(zr)
                results[name]["freq_ratio"].append(fr)
                results[name]["zeta_bias_crb"].append(zb_)
                per_mode.append({"damping_std_over_crb": round(zr, 3), "frequency_std_over_crb": round(fr, 3),
                                 "damping_bias_over_crb": round(zb_, 3),
                                 "damping_rel_error_median": float(np.median(np.abs(z[ok] / m.damping_ratio - 1))),
                                 "damping_rel_error_worst": float(np.max(np.abs(z[ok] / m.damping_ratio - 1)))})
            case["estimators"][name] = per_mode
        out["cases"].append(case)
    for name, r in results.items():
        out["estimators"][name] = {
            "damping_std_over_crb_median": float(np.median(r["zeta_ratio"])) if r["zeta_ratio"] else None,
            "damping_std_over_crb_max": float(np.max(r["zeta_ratio"])) if r["zeta_ratio"] else None,
            "frequency_std_over_crb_median": float(np.median(r["freq_ratio"])) if r["freq_ratio"] else None,
            "frequency_std_over_crb_max": float(np.max(r["freq_ratio"])) if r["freq_ratio"] else None,
            "damping_bias_over_crb_max_abs": float(np.max(np.abs(r["zeta_bias_crb"]))) if r["zeta_bias_crb"] else None,
            "missed_modes": r["missed"],
            "time_per_record_s": float(np.mean(r["time_s"])),
        }
    base = out["estimators"]["era"]["time_per_record_s"]
    for name in ESTIMATORS:
        out["estimators"][name]["time_relative_to_era"] = out["estimators"][name]["time_per_record_s"] / base
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
