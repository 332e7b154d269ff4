"""Simulated-time speed-up of the digital twin with the drivers in the loop.

Runs a rehearsal like a campaign step on ``flexible_pylon``: PI rotor-speed control
at 2000 rpm, the tunnel stepping through 7-12 m/s, a tap every 20 s, every device
polled on a 20 ms tick (50 Hz, a procedure's tick), for ``--minutes`` of simulated
time (default 10). Prints one JSON object:

* ``sim_s``, ``wall_s``, ``speedup`` = sim_s / wall_s (aim: 600 s in < 30 s, i.e. >= 20);
* ``baseline_twin_only_speedup``: the same twin stepped alone (no drivers) in the
  same run, and ``driver_overhead`` = twin-only speed-up / full speed-up;
* the samples delivered and the rotor-speed error (a check that the run is real).

Usage: ``python benchmarks/sim_speed.py [--minutes 10] [--tick-ms 20] [--wire]``
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from whirlrig.drivers.rigset import open_rig_devices
from whirlrig.drivers.speed_control import RotorSpeedControl, duty_map_from_motor
from whirlrig.base.clock import SimClock
from whirlrig.base.config import load_rig


def run_full(rig, sim_s: float, tick_s: float, backend: str) -> dict:
    t_build = time.perf_counter()
    devs = open_rig_devices(rig, backend=backend, seed=3)
    build_s = time.perf_counter() - t_build
    try:
        twin = devs.twin
        # warm the model grid outside the timed loop (a campaign does it once per rig)
        for v in np.arange(0.0, 13.0, twin.whirl.dv):
            for rpm in (1900.0, 2000.0, 2100.0):
                twin.whirl.discrete(float(v), rpm)
        ff = duty_map_from_motor(twin.motor_constants, float(twin.pwm_cfg.supply_V))
        pi = RotorSpeedControl(devs.pwm, devs.tach, devs.clock, feedforward=ff)
        speeds = [7.0, 8.0, 9.0, 10.0, 11.0, 12.0]
        step_s = sim_s / len(speeds)
        n_ticks = int(round(sim_s / tick_s))
        n_samples = 0
        errs = []
        t0 = time.perf_counter()
        pi.start(2000.0)
        devs.tunnel.set_speed(speeds[0])
        for i in range(n_ticks):
            t = i * tick_s
            j = min(int(t // step_s), len(speeds) - 1)
            if devs.tunnel.reading().setpoint_m_s != speeds[j]:
                devs.tunnel.set_speed(speeds[j])
            if i % int(20.0 / tick_s) == 0 and t > 5.0:
                twin.tap(pitch_N_m_s=0.002, yaw_N_m_s=0.001)
            devs.clock.sleep(tick_s)
            for s in devs.poll():
                n_samples += len(s) if hasattr(s, "names") else 1
            st = pi.update()
            if t > 10.0 and st.rpm is not None:
                errs.append(st.rpm - 2000.0)
        wall = time.perf_counter() - t0
        health = {k: {"frames_ok": h.frames_ok, "frames_bad": h.frames_bad, "lost_samples": h.lost_samples}
                  for k, h in devs.health().items()}
    finally:
        devs.close()
    e = np.asarray(errs)
    return {"wall_s": wall, "open_s": build_s, "samples": n_samples, "rpm_error_rms": float(np.sqrt(np.mean(e**2))),
            "rpm_error_max_abs": float(np.max(np.abs(e))), "health": health}


def run_twin_only(rig, sim_s: float, tick_s: float) -> float:
    from whirlrig.drivers.sim.twin import RigTwin

    clock = SimClock()
    twin = RigTwin(rig, clock, seed=3)
    fw = twin.pwm_fw
    fw.handle(("CFG", "HBTO", "10000"), 0)
    fw.handle(("EN", "1"), 0)
    fw.handle(("DUTY", "45.0"), 0)
    twin.tunnel.setpoint = 9.0
    for v in np.arange(0.0, 13.0, twin.whirl.dv):
        for rpm in (1900.0, 2000.0, 2100.0):
            twin.whirl.discrete(float(v), rpm)
    n = int(round(sim_s / tick_s))
    t0 = time.perf_counter()
    for _ in range(n):
        fw.last_rx_ns = clock.now_ns()
        clock.advance(tick_s)
        twin.take_accel()
        twin.take_pulses()
        twin.take_dp()
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--tick-ms", type=float, default=20.0)
    ap.add_argument("--wire", action="store_true", help="wire-level emulators (pty + virtual CAN) instead of sim://")
    args = ap.parse_args()
    rig = load_rig("flexible_pylon")
    sim_s = args.minutes * 60.0
    tick = args.tick_ms / 1000.0
    full = run_full(rig, sim_s, tick, "wire" if args.wire else "sim")
    twin_wall = run_twin_only(rig, sim_s, tick)
    out = {
        "benchmark": "sim_speed",
        "backend": "wire" if args.wire else "sim",
        "sim_s": sim_s,
        "tick_s": tick,
        "wall_s": round(full["wall_s"], 3),
        "speedup": round(sim_s / full["wall_s"], 2),
        "target_speedup": 20.0,
        "baseline_twin_only_wall_s": round(twin_wall, 3),
        "baseline_twin_only_speedup": round(sim_s / twin_wall, 2),
        "driver_overhead": round(full["wall_s"] / twin_wall, 2),
        "open_s": round(full["open_s"], 3),
        "samples": full["samples"],
        "rpm_error_rms": round(full["rpm_error_rms"], 3),
        "rpm_error_max_abs": round(full["rpm_error_max_abs"], 3),
        "health": full["health"],
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
