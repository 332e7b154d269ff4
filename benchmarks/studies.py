"""Benchmark: the study engine on the same work in one run, serial vs the local pool vs a 2-worker Dask
``LocalCluster``.

Two studies:
* a 1000-run rigid-blade Monte-Carlo V_crit study of the demonstrator (its default uncertainty file,
  7 inputs: Saltelli's design, 111 base samples x 9 = 999 runs, plus the nominal run);
* a 40 x 40 stability map (flexible blades, 65 DOF): pylon length 0.08-0.14 m against rotor speed
  1000-3000 rpm at 12 m/s, one column per task.

Each engine starts cold (no model built yet in any worker; the pool's start-up included, the cluster's
start-up reported apart) and stays up; the work is interleaved in slices (serial, pool, cluster on each
slice in turn) so that the load of a shared machine falls on every engine alike. Figures: wall times and
the ratios serial/pool and pool/cluster (on a loaded machine these measure the share of the cores the
workers got); the CPU time of the evaluations in the workers against serial (the work each engine
repeats, e.g. cold caches in every worker; insensitive to load); the wall overhead per point (workers x
wall - serial wall, over the points; it includes the load); and, from a no-op evaluation chunked the
same way, the bare per-point cost of each engine.
Prints one JSON object. ``--quick`` runs 100 runs and a 10 x 10 map.

    python benchmarks/studies.py [--quick] [--workers 2]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")            # as the CLI: one BLAS thread per process


def noop(chunk) -> list:
    return [{"ok": True} for _ in chunk.items]


def timed_evaluate(chunk) -> list:
    """The real evaluation, with the CPU time [s] each point took in its worker (``_cpu_s``)."""
    from whirlrig.rig.studies.executor import Chunk
    from whirlrig.rig.studies.points import evaluate_chunk

    out = []
    for i, item in zip(chunk.indices, chunk.items):
        c0 = time.process_time()
        res = evaluate_chunk(Chunk(chunk.kind, chunk.shared, (i,), (item,)))[0]
        out.append(dict(res, _cpu_s=time.process_time() - c0))
    return out


def drive(executor, fn, kind, shared, items, max_size) -> tuple[float, list]:
    """Wall time and results of ``items`` on ``executor`` (chunked as run_points does; the engine stays up)."""
    from whirlrig.rig.studies.run import chunks_of

    out = [None] * len(items)
    t0 = time.perf_counter()
    for chunk, results in executor.run(fn, chunks_of(kind, shared, items, executor.workers, max_size)):
        for i, r in zip(chunk.indices, results):
            out[i] = r
    return time.perf_counter() - t0, out


def uq_study(runs: int):
    from whirlrig.rig.commands import uq

    p = argparse.ArgumentParser()
    uq.configure(p)
    args = p.parse_args(["flexible_pylon", "--rigid-blades", "--samples", str(runs)])
    study = uq.build_study(args)
    from whirlrig.rig.studies.uq import sample_inputs

    return study, sample_inputs(study)[1]


def map_study(n: int):
    from whirlrig.rig.studies import ModelOptions, Parameter, RigBase, StabilityMap

    study = StabilityMap(RigBase.load("flexible_pylon"), Parameter.from_spec(f"pylon.length_m=0.08:0.14:{n}", "--x", True),
                         Parameter.from_spec(f"operating.rotor_speed_rpm=1000:3000:{n}", "--y", True), 12.0,
                         ModelOptions())
    return study, study.columns()


def compare(name, study, items, workers, cluster_address, points_per_item=1, slices=4) -> dict:
    """The same items on every engine, interleaved in ``slices`` (serial, pool, cluster on each slice in
    turn), so that the load of a shared machine falls on all engines alike; engines stay up between slices."""
    import numpy as np

    from whirlrig.rig.studies import DaskExecutor, PoolExecutor, SerialExecutor
    from whirlrig.rig.studies.points import WORKER_CACHE
    from whirlrig.rig.studies.run import _work

    kind, shared = _work(study)
    max_size = 16 if kind == "point" else 1
    engines = {"serial": SerialExecutor(), "local_pool": PoolExecutor(workers), "cluster": DaskExecutor(cluster_address)}
    WORKER_CACHE.clear()                          # every engine starts cold
    walls = {k: 0.0 for k in engines}
    results = {k: [None] * len(items) for k in engines}
    try:
        for sl in np.array_split(np.arange(len(items)), slices):
            for label, ex in engines.items():
                wall, res = drive(ex, timed_evaluate, kind, shared, [items[i] for i in sl], max_size)
                walls[label] += wall
                for i, r in zip(sl, res):
                    results[label][i] = r
        noop_walls = {label: drive(ex, noop, kind, shared, items, max_size)[0] for label, ex in engines.items()}
    finally:
        for ex in engines.values():
            ex.close()
    n = len(items) * points_per_item
    out: dict = {"items": len(items), "points": n, "slices": slices}
    cpu = {label: sum(r.pop("_cpu_s", 0.0) for r in results[label] if r) for label in engines}
    for label in engines:
        out[label] = {"wall_s": walls[label], "evaluation_cpu_s": cpu[label], "noop_wall_s": noop_walls[label],
                      "noop_per_point_ms": 1e3 * noop_walls[label] / n,
                      "failed": sum(1 for r in results[label] if r is None or "error" in r)}
        print(f"{name} {label}: {walls[label]:.1f} s wall, {cpu[label]:.1f} s CPU in evaluation", file=sys.stderr)
    for label in ("local_pool", "cluster"):
        e = out[label]
        e["wall_overhead_per_point_ms"] = 1e3 * (workers * walls[label] - walls["serial"]) / n
        e["evaluation_cpu_over_serial"] = cpu[label] / cpu["serial"]
    out["ratio_serial_over_pool"] = walls["serial"] / walls["local_pool"]
    out["ratio_pool_over_cluster"] = walls["local_pool"] / walls["cluster"]
    out["same_results_on_every_engine"] = all(results[label] == results["serial"] for label in ("local_pool", "cluster"))
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="100 Monte-Carlo runs and a 10 x 10 map")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    from distributed import LocalCluster

    runs, n_map = (100, 10) if args.quick else (1000, 40)
    t0 = time.perf_counter()
    with LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=50) as cluster:
        cluster_start = time.perf_counter() - t0
        uq, uq_items = uq_study(runs)
        mp, map_items = map_study(n_map)
        out = {"cpu_count": os.cpu_count(), "workers": args.workers, "cluster_start_s": cluster_start,
               "uq_rigid": compare("uq", uq, uq_items, args.workers, cluster.scheduler_address),
               "map_flexible": compare("map", mp, map_items, args.workers, cluster.scheduler_address, n_map)}
    out["uq_rigid"]["model_runs"] = len(uq_items)
    out["map_flexible"]["grid"] = f"{n_map} x {n_map}"
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
