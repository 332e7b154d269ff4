"""The near-flutter evaluation set: per category the damping error over its bound, and the targets.

Seeded records of issue 10's categories (:mod:`whirlrig.analysis.evaluation`; by default the
twelfth round's confirmation seeds ``CONFIRM13_SEEDS``, never used for tuning), each identified by :func:`whirlrig.analysis.identify.identify` and scored
against its truth: the ratio of the damping error to the record's bound (the exact Cramer-Rao
bound of damped exponentials on a free decay, the Whittle Fisher information of the stationary
part plus the exact information of the tap part on ambient and tap-on-ambient records), the
found/missed/spurious modes, signs and whirl tags. The bound is the baseline, computed in the same
run for the same record. Beside it, how honest the reported stds are (what the damping interlock
trusts): the error over the std the identification reported, per category and pooled, with its rms
(1 when calibrated), median of its magnitude (0.674) and share within 2 (0.954).

    python benchmarks/near_flutter_set.py [--per-category N] [--seeds confirm13|confirm12|...|eval|dev|...|dev12]
                                          [--categories combined ...]

``--seeds``: ``confirm13`` (default; run once at the start and once at the end of the twelfth round, on
the code before and after it), ``confirm12`` (the eleventh round's: seen since), ``confirm11`` (the tenth round's: seen since), ``confirm10`` (the ninth round's: seen since), ``confirm9`` (the eighth round's: seen since), ``confirm8`` (the seventh round's: seen since), ``confirm7`` and ``confirm6`` (the sixth round's confirmation seeds: seen since), ``confirm5``, ``confirm4``,
``confirm3`` and ``confirm`` (the earlier rounds': seen since), ``eval`` (the first round's evaluation
seeds: seen since), ``dev``/``dev2``/.../``dev12`` (development).

Prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from whirlrig.analysis.evaluation import CATEGORIES, EXTRA_CATEGORIES, SEED_SETS, evaluate, std_calibration, summarise  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--per-category", type=int, default=10)
    ap.add_argument("--seeds", choices=sorted(SEED_SETS), default="confirm13")
    ap.add_argument("--categories", nargs="+", choices=CATEGORIES + EXTRA_CATEGORIES, default=list(CATEGORIES),
                    help="the nine by default; 'combined' draws 2-4 of their stresses at once")
    args = ap.parse_args()
    t0 = time.perf_counter()
    scores = evaluate(args.per_category, seeds=SEED_SETS[args.seeds], categories=tuple(args.categories))
    summary = summarise(scores)
    out = {"seeds": args.seeds, "first_seed": SEED_SETS[args.seeds][0], "cases": len(scores), "ok": sum(s.ok for s in scores), "seconds": time.perf_counter() - t0,
           "targets": "free decay: |error| <= max(3 bound, 5 % |zeta|, 0.02 %); ambient and tap on ambient: "
                      "|error| <= max(4 bound, 0.02 %); determinable modes found; sign and whirl right; "
                      "no spurious mode in 1-6 Hz",
           "categories": {k: v.to_dict() for k, v in summary.items()},
           # the reported std against the errors, pooled: calibrated means rms 1, 95 % within 2
           "all_error_over_reported_std": {
               f"{kind}_{whirl}": std_calibration([m.std_z for s in scores if s.case.free_decay == (kind == "free_decay")
                                                   for m in s.modes if m.found and (whirl == "all" or m.whirl == whirl)])
               for kind in ("free_decay", "ambient") for whirl in ("all", "backward", "forward")}}
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
