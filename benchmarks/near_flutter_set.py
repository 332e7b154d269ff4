"""The near-flutter evaluation set: per category the damping error over its bound, and the targets.

Seeded records of issue 10's categories (:mod:`whirlrig.analysis.evaluation`; by default the
ninth round's confirmation seeds ``CONFIRM10_SEEDS``, never used for tuning), each identified by :func:`whirlrig.analysis.identify.identify` and scored
against its truth: the ratio of the damping error to the record's bound (the exact Cramer-Rao
bound of damped exponentials on a free decay, the Whittle Fisher information of the stationary
part plus the exact information of the tap part on ambient and tap-on-ambient records), the
found/missed/spurious modes, signs and whirl tags. The bound is the baseline, computed in the same
run for the same record.

    python benchmarks/near_flutter_set.py [--per-category N] [--seeds confirm12|confirm11|...|eval|dev|...|dev11]

``--seeds``: ``confirm12`` (default; run once at the start and once at the end of the eleventh round, on
the code before and after it), ``confirm11`` (the tenth round's: seen since), ``confirm10`` (the ninth round's: seen since), ``confirm9`` (the eighth round's: seen since), ``confirm8`` (the seventh round's: seen since), ``confirm7`` and ``confirm6`` (the sixth round's confirmation seeds: seen since), ``confirm5``, ``confirm4``,
``confirm3`` and ``confirm`` (the earlier rounds': seen since), ``eval`` (the first round's evaluation
seeds: seen since), ``dev``/``dev2``/.../``dev11`` (development).

Prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from whirlrig.analysis.evaluation import SEED_SETS, evaluate, summarise  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--per-category", type=int, default=10)
    ap.add_argument("--seeds", choices=sorted(SEED_SETS), default="confirm12")
    args = ap.parse_args()
    t0 = time.perf_counter()
    scores = evaluate(args.per_category, seeds=SEED_SETS[args.seeds])
    out = {"seeds": args.seeds, "first_seed": SEED_SETS[args.seeds][0], "cases": len(scores), "ok": sum(s.ok for s in scores), "seconds": time.perf_counter() - t0,
           "targets": "free decay: |error| <= max(3 bound, 5 % |zeta|, 0.02 %); ambient and tap on ambient: "
                      "|error| <= max(4 bound, 0.02 %); determinable modes found; sign and whirl right; "
                      "no spurious mode in 1-6 Hz",
           "categories": {k: v.to_dict() for k, v in summarise(scores).items()}}
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
