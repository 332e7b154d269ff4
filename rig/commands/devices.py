"""``whirl devices RIG``: list the rig's devices and stream a few seconds of readings.

    whirl devices flexible_pylon                         # digital twin, devices idle
    whirl devices flexible_pylon --rpm 2000 --tunnel 9  # spin up (PI loop) with the tunnel at 9 m/s
    whirl devices flexible_pylon --backend wire --rpm 2000 --tap 3
    whirl devices my_rig.yaml --backend hardware --seconds 5 --json

``--backend sim`` runs the twin in process, ``wire`` puts the same twin behind the
real protocols (pty serial pairs, python-can virtual bus) and uses the real serial
and CAN drivers; both run on simulated time, faster than real time. ``hardware``
opens the URLs of the rig file on real time; it only moves the motor or the tunnel
when ``--rpm`` or ``--tunnel`` are given.
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np

from ._common import add_rig_arguments, option_number, rotor_speed_option
from ...base.config import load_rig
from ...drivers.rigset import BACKENDS


def configure(p: argparse.ArgumentParser) -> None:
    add_rig_arguments(p)
    p.add_argument("--backend", choices=BACKENDS, default="sim",
                   help="sim: digital twin in process; wire: the twin behind the real protocols "
                        "(pty + virtual CAN); hardware: the URLs of the rig file (default: sim)")
    p.add_argument("--seconds", type=float, default=3.0, help="how long to stream (simulated time for sim/wire)")
    p.add_argument("--interval", type=float, default=0.5, help="seconds between printed lines")
    p.add_argument("--rpm", type=float, default=None, help="spin the rotor up to this speed (PI loop on the tachometer)")
    p.add_argument("--tunnel", dest="tunnel_m_s", type=float, default=None, help="tunnel speed setpoint [m/s]")
    p.add_argument("--tap", type=float, default=None, metavar="T",
                   help="sim/wire: tap the pylon at T seconds (0.003 N.m.s on pitch)")
    p.add_argument("--seed", type=int, default=None, help="seed of the digital twin (default: sim.seed)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of tables")


def _rms(x) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else float("nan")


def run(args) -> int:
    from ...drivers.rigset import check_device_urls, open_rig_devices, refuse_simulated_devices
    from ...drivers.speed_control import RotorSpeedControl, duty_map_from_motor

    rig = load_rig(args.config, args.overrides)
    check_device_urls(rig)
    refuse_simulated_devices(rig, args.backend)
    option_number(args.seconds, "--seconds", "s", minimum=0.001, maximum=3600.0,
                  why="a few seconds of readings; at most an hour")
    option_number(args.interval, "--interval", "s", minimum=0.001, maximum=3600.0,
                  why="seconds between printed lines")
    option_number(args.tap, "--tap", "s", nonneg=True, maximum=3600.0, why="a time within the stream")
    if args.rpm is not None:
        rotor_speed_option(rig, args.rpm)
    option_number(args.tunnel_m_s, "--tunnel", "m_s", nonneg=True, maximum=300.0,
                  why="a subsonic tunnel speed; the tunnel device caps it at its max_speed_m_s")
    devs = open_rig_devices(rig, backend=args.backend, seed=args.seed)
    lines, listing = [], []
    try:
        for name, dev in devs.devices().items():
            listing.append({"name": name, "kind": dev.kind, "url": devs.urls[name], "backend": dev.backend,
                            "class": type(dev).__name__})
        if not args.json:
            print(f"rig {rig.name}: backend {args.backend}" +
                  (f", twin model: {devs.twin.model_source}" if devs.twin is not None else ""))
            print(f"{'device':8s} {'kind':7s} {'backend':8s} url")
            for d in listing:
                print(f"{d['name']:8s} {d['kind']:7s} {d['backend']:8s} {d['url']}")
            print()
        pi = None
        if args.rpm is not None:
            ff = None
            if devs.twin is not None:
                ff = duty_map_from_motor(devs.twin.motor_constants, float(devs.twin.pwm_cfg.supply_V))
            pi = RotorSpeedControl(devs.pwm, devs.tach, devs.clock, feedforward=ff)
            pi.start(args.rpm)
        if args.tunnel_m_s is not None:
            devs.tunnel.set_speed(args.tunnel_m_s)
        tick = 0.02
        t0 = devs.clock.now_ns()
        next_print = args.interval
        tapped = args.tap is None or devs.twin is None
        pitch, yaw = [], []
        if not args.json:
            print(f"{'t [s]':>7s} {'tach':>8s} {'rpm':>8s} {'duty %':>7s} {'tunnel m/s':>10s} "
                  f"{'pitch rms rad/s2':>16s} {'yaw rms rad/s2':>14s}")
        while True:
            devs.clock.sleep(tick)
            t = (devs.clock.now_ns() - t0) / 1e9
            if not tapped and t >= args.tap:
                devs.twin.tap(pitch_N_m_s=0.003)
                tapped = True
            for s in devs.poll():
                if s.channel == "accel":
                    pitch.extend(s.values[:, 0].tolist())
                    yaw.extend(s.values[:, 1].tolist())
            if pi is not None:
                pi.update()
            if t + 1e-9 >= next_print:
                rd = devs.tach.reading()
                tu = devs.tunnel.reading()
                row = {"t_s": round(t, 3), "tach_state": rd.state, "rpm": None if rd.rpm is None else round(rd.rpm, 2),
                       "duty_percent": round(devs.pwm.commanded_percent, 2),
                       "tunnel_m_s": None if math.isnan(tu.speed_m_s) else round(tu.speed_m_s, 3),
                       "pitch_acc_rms_rad_s2": round(_rms(pitch), 4), "yaw_acc_rms_rad_s2": round(_rms(yaw), 4),
                       "accel_samples": len(pitch)}
                lines.append(row)
                if not args.json:
                    rpm = "-" if row["rpm"] is None else f"{row['rpm']:.1f}"
                    tun = "-" if row["tunnel_m_s"] is None else f"{row['tunnel_m_s']:.2f}"
                    print(f"{t:7.2f} {rd.state:>8s} {rpm:>8s} {row['duty_percent']:7.2f} {tun:>10s} "
                          f"{row['pitch_acc_rms_rad_s2']:16.4f} {row['yaw_acc_rms_rad_s2']:14.4f}")
                pitch, yaw = [], []
                next_print += args.interval
            if t + 1e-9 >= args.seconds:
                break
        health = {k: {f: getattr(h, f) for f in ("connected", "state", "frames_ok", "frames_bad", "timeouts", "retries",
                                                  "reconnects", "lost_samples", "error_frames", "last_error")}
                  | {"counters": dict(h.counters)}
                  for k, h in devs.health().items()}
    finally:
        devs.close()
    if args.json:
        print(json.dumps({"rig": rig.name, "backend": args.backend, "devices": listing, "readings": lines,
                          "health": health}))
    else:
        print()
        print(f"{'device':8s} {'state':9s} {'ok':>8s} {'bad':>5s} {'tmo':>4s} {'retry':>5s} {'lost':>5s} "
              f"{'errfr':>5s}  other")
        for k, h in health.items():
            other = ", ".join(f"{a}={b}" for a, b in h["counters"].items() if b)
            print(f"{k:8s} {h['state']:9s} {h['frames_ok']:8d} {h['frames_bad']:5d} {h['timeouts']:4d} "
                  f"{h['retries']:5d} {h['lost_samples']:5d} {h['error_frames']:5d}  {other}"
                  + (f"  last error: {h['last_error']}" if h["last_error"] else ""))
    return 0
