"""Speed of ``identify`` on a 300 s, 200 Hz record, against a plain ERA call measured in the same run.

The issue's target: the median call time of ``whirl identify`` on a 300 s, 200 Hz record stays no
worse than before the near-flutter work. Wall time depends on the machine's load, so the figure
is a ratio: the median time of :func:`whirlrig.analysis.identify.identify` over the median time of
a plain ERA call (one stabilization diagram, orders 2-24, on the same record low-passed and
decimated to 25 Hz), both measured here, interleaved. ``BASELINE_RATIO`` is that ratio measured with
the same script on the code before the change (commit ef48c83), on the same records.

    python benchmarks/identify_speed.py [--repeats N]

Prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from whirlrig.analysis.era import era  # noqa: E402
from whirlrig.analysis.identify import identify  # noqa: E402
from whirlrig.analysis.preprocess import lowpass_decimate  # noqa: E402
from whirlrig.analysis.signals import SyntheticMode, ambient, free_decay  # noqa: E402

#: median identify / median ERA measured on ef48c83 with this script, 11 repeats (2 cores, load 1.0):
#: identify 0.135 s (ambient) and 0.138 s (tap, taken for ambient then), ERA 0.045 s
BASELINE_RATIO = {"ambient": 3.02, "tap": 3.09}

MODES = (SyntheticMode(2.0, 0.01, "backward"), SyntheticMode(3.8, 0.02, "forward", 0.6, 0.5, 60.0))


def records() -> dict:
    amb = ambient(MODES, fs_hz=200.0, duration_s=300.0, seed=11, forcing="colored")
    tap = free_decay(MODES, fs_hz=200.0, duration_s=300.0, taps_s=(20.0,), seed=12)
    # the tap rides on the ambient response (10x its level)
    sig = {k: 10.0 * tap.clean[k] / np.std(tap.clean[k][4000:5000]) + amb.signals[k] for k in amb.signals}
    return {"ambient": (amb.t_s, amb.signals), "tap": (tap.t_s, sig)}


def plain_era(t, sig):
    y = np.vstack([sig["pitch"], sig["yaw"]])
    y = y - y.mean(axis=1, keepdims=True)
    yd, fs, _ = lowpass_decimate(y, 200.0, 10.0)
    return era(yd[:, : int(60 * fs)], fs, list(range(2, 25, 2)))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    out = {"record": "300 s at 200 Hz, two whirl modes, 20 dB", "repeats": args.repeats, "cases": {}}
    for name, (t, sig) in records().items():
        identify(t, sig)
        plain_era(t, sig)
        t_id, t_era = [], []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            identify(t, sig)
            t_id.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            plain_era(t, sig)
            t_era.append(time.perf_counter() - t0)
        ratio = float(np.median(t_id) / np.median(t_era))
        base = BASELINE_RATIO.get(name)
        out["cases"][name] = {
            "identify_median_s": float(np.median(t_id)), "plain_era_median_s": float(np.median(t_era)),
            "identify_over_era": ratio, "baseline_identify_over_era": base,
            "relative_to_baseline": None if base is None else ratio / base,
        }
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
