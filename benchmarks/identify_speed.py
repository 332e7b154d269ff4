"""Speed of ``identify`` on 300 s, 200 Hz records, against the code before the near-flutter work, in the same run.

The issue's target: the median call time of ``whirl identify`` on a 300 s, 200 Hz record stays no
worse than before. Wall time depends on the machine's load, so every figure is a ratio to a plain
ERA call (one stabilization diagram, orders 2-24, on 60 s of the record low-passed and decimated to
25 Hz) measured interleaved with it, and the code before the change (``BASELINE_COMMIT``, extracted
with ``git archive`` into a temporary directory) runs the same loop in this run.

Records: an ambient record (coloured turbulence); taps of 10, 20 and 40 times the ambient level on
it at 20 s (the baseline takes the 10x one for an ambient record: it did not see such taps).

    python benchmarks/identify_speed.py [--repeats N] [--rounds R]

Both codes run in subprocesses, alternating ``R`` rounds (the load changes during a run). Prints
one JSON object: per record the median times, the ratios to ERA and the ratio new/baseline.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

BASELINE_COMMIT = "ef48c83"
ROOT = Path(__file__).resolve().parents[1]


def records() -> dict:
    from whirlrig.analysis.signals import SyntheticMode, ambient, free_decay

    modes = (SyntheticMode(2.0, 0.01, "backward"), SyntheticMode(3.8, 0.02, "forward", 0.6, 0.5, 60.0))
    amb = ambient(modes, fs_hz=200.0, duration_s=300.0, seed=11, forcing="colored")
    tap = free_decay(modes, fs_hz=200.0, duration_s=300.0, taps_s=(20.0,), seed=12)
    out = {"ambient": (amb.t_s, amb.signals)}
    for g in (10, 20, 40):
        out[f"tap_{g}x"] = (amb.t_s, {k: g * tap.clean[k] / np.std(tap.clean[k][4000:5000]) + amb.signals[k]
                                      for k in amb.signals})
    return out


def plain_era(t, sig):
    from whirlrig.analysis.era import era
    from whirlrig.analysis.preprocess import lowpass_decimate

    y = np.vstack([sig["pitch"], sig["yaw"]])
    y = y - y.mean(axis=1, keepdims=True)
    yd, fs, _ = lowpass_decimate(y, 200.0, 10.0)
    return era(yd[:, : int(60 * fs)], fs, list(range(2, 25, 2)))


def measure(repeats: int) -> dict:
    """Median identify and ERA times per record, and what identify found."""
    from whirlrig.analysis.identify import identify

    out = {}
    for name, (t, sig) in records().items():
        res = identify(t, sig)
        plain_era(t, sig)
        t_id, t_era = [], []
        for _ in range(repeats):
            t0 = time.perf_counter()
            identify(t, sig)
            t_id.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            plain_era(t, sig)
            t_era.append(time.perf_counter() - t0)
        out[name] = {"identify_median_s": float(np.median(t_id)), "plain_era_median_s": float(np.median(t_era)),
                     "identify_over_era": float(np.median(t_id) / np.median(t_era)), "excitation": res.excitation,
                     "modes": [[round(m.frequency_hz, 3), round(m.damping_ratio, 5)] for m in res.modes]}
    return out


def _in_subprocess(tree: str, repeats: int) -> dict:
    """:func:`measure` in a fresh interpreter with ``tree`` first on the path (its ``whirlrig``)."""
    env = dict(os.environ, PYTHONPATH=tree)
    code = (f"import json, sys; sys.path.insert(0, {str(ROOT / 'benchmarks')!r}); import identify_speed as b; "
            f"print(json.dumps(b.measure({repeats})))")
    run = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, cwd=tree)
    if run.returncode != 0:
        raise RuntimeError(run.stderr.strip().splitlines()[-1] if run.stderr.strip() else "measurement failed")
    return json.loads(run.stdout.strip().splitlines()[-1])


def compare(repeats: int, rounds: int) -> tuple[list, list]:
    """``rounds`` alternating measurements of this tree and of ``BASELINE_COMMIT`` (the load
    changes during a run: alternating, each code sees the same mix)."""
    with tempfile.TemporaryDirectory() as tmp:
        arch = subprocess.run(["git", "-C", str(ROOT), "archive", BASELINE_COMMIT], check=True, capture_output=True)
        subprocess.run(["tar", "-x", "-C", tmp], input=arch.stdout, check=True)
        new, old = [], []
        for _ in range(rounds):
            new.append(_in_subprocess(str(ROOT), repeats))
            old.append(_in_subprocess(tmp, repeats))
    return new, old


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="calls per record and round")
    ap.add_argument("--rounds", type=int, default=3, help="alternating rounds of the new and the baseline code")
    args = ap.parse_args()
    new, old = compare(args.repeats, args.rounds)
    out = {"record": "300 s at 200 Hz, two whirl modes, 20 dB; ratios to a plain ERA call in the same process",
           "repeats": args.repeats, "rounds": args.rounds, "baseline_commit": BASELINE_COMMIT, "cases": {}}
    for name in new[0]:
        rn = float(np.median([r[name]["identify_over_era"] for r in new]))
        rb = float(np.median([r[name]["identify_over_era"] for r in old]))
        out["cases"][name] = {
            "identify_over_era": rn, "baseline_identify_over_era": rb, "relative_to_baseline": rn / rb,
            "identify_median_s": float(np.median([r[name]["identify_median_s"] for r in new])),
            "baseline_median_s": float(np.median([r[name]["identify_median_s"] for r in old])),
            "excitation": new[0][name]["excitation"], "baseline_excitation": old[0][name]["excitation"],
            "modes": new[0][name]["modes"], "baseline_modes": old[0][name]["modes"]}
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
