"""``whirl propeller``: propeller thrust, torque and power against airspeed (BEMT vs APC's data)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ._common import add_rig_arguments
from ._paths import output_dir
from ...base.config import load_rig
from ...base.errors import ConfigError

__all__ = ["configure", "run", "propeller_table", "plot_propeller"]


def configure(p):
    p.description = (
        "Compute the propeller's thrust, shaft torque and shaft power against tunnel airspeed at one rotor "
        "speed with the blade element momentum theory (BEMT) used by the whirl-flutter prediction, and "
        "compare them with the manufacturer's data where the package has it (APC 15.75x13-3 at 1000 and "
        "2000 rpm, thesis Appendix D). Use it to check the propeller model before a campaign, to size the "
        "motor (torque and power at the highest airspeed) and to read the windmilling speed where thrust "
        "vanishes.")
    p.epilog = ("Example: whirl propeller flexible_pylon --rpm 2000 --plot figures/   "
                "(with APC's table at this rpm and no --v-* option, the airspeeds are APC's own.)")
    add_rig_arguments(p)
    p.add_argument("--rpm", type=float, metavar="RPM",
                   help="rotor speed in rev/min (default: the rig's operating.rotor_speed_rpm)")
    p.add_argument("--v-min", type=float, metavar="M_S", help="lowest tunnel airspeed in m/s (default 0)")
    p.add_argument("--v-max", type=float, metavar="M_S",
                   help="highest airspeed in m/s (default: past the windmilling speed, 1.25 x pitch x rev/s, "
                        "or the rig's highest test airspeed if larger)")
    p.add_argument("--v-step", type=float, metavar="M_S", help="airspeed step in m/s (default 0.5)")
    p.add_argument("--json", action="store_true",
                   help='print one JSON object {"rpm", "v_m_s", "thrust_N", "torque_Nm", "power_W", ...} '
                        "instead of the table")
    p.add_argument("--plot", metavar="DIR",
                   help="write PNG figures to DIR: thrust and torque against airspeed (BEMT and APC's data), "
                        "and the spanwise inflow angle, angle of attack and induced velocities at three airspeeds")


def _speeds(rig, args, rpm, apc) -> np.ndarray:
    explicit = any(x is not None for x in (args.v_min, args.v_max, args.v_step))
    if apc is not None and not explicit:
        return np.asarray(apc["v_m_s"], dtype=float)
    lo = 0.0 if args.v_min is None else float(args.v_min)
    step = 0.5 if args.v_step is None else float(args.v_step)
    if args.v_max is None:
        hi = float(rig.operating.free_stream_max_m_s)
        bl = rig.propeller.blade
        if bl.kind == "geometry":
            hi = max(hi, 1.25 * float(bl.pitch_m) * rpm / 60.0)
        hi = math.ceil(hi / step - 1e-9) * step
    else:
        hi = float(args.v_max)
    if not (math.isfinite(step) and step > 0):
        raise ConfigError("--v-step", "v_step", "a positive airspeed step in m/s", args.v_step)
    if not (math.isfinite(lo) and lo >= 0):
        raise ConfigError("--v-min", "v_min", "an airspeed >= 0 m/s", args.v_min)
    if not (math.isfinite(hi) and hi >= lo):
        raise ConfigError("--v-max", "v_max", f"an airspeed >= the lowest airspeed ({lo:g} m/s)", args.v_max)
    n = int(math.floor((hi - lo) / step + 1e-9)) + 1
    if n > 2000:
        raise ConfigError("--v-step", "v_step", f"at most 2000 airspeeds (got {n}); use a larger step", step)
    return lo + step * np.arange(n)


def propeller_table(rig, rpm: float | None = None, speeds=None, args=None) -> dict:
    """Run the BEMT over airspeed for a rig; the dict behind the table, the JSON and the plots."""
    from ...predictions.bemt import options_from_rig, propeller_performance
    from ...predictions.geometry import packaged_performance, rotor_from_rig

    rpm = float(rig.operating.rotor_speed_rpm if rpm is None else rpm)
    if not (math.isfinite(rpm) and rpm > 0):
        raise ConfigError("--rpm", "rpm", "a rotor speed > 0 rev/min", rpm)
    rotor = rotor_from_rig(rig)
    apc = packaged_performance(rotor.name, rpm) if rotor.blade_kind == "geometry" else None
    if speeds is None:
        speeds = _speeds(rig, args, rpm, apc)
    omega = rpm * 2.0 * math.pi / 60.0
    air = rig.air
    opts = options_from_rig(rig)
    perf = propeller_performance(rotor, speeds, omega, air.density_kg_m3, air.speed_of_sound_m_s,
                                 air.kinematic_viscosity_m2_s, **opts)
    v0 = _zero_thrust(rotor, perf, omega, air, opts)
    out = {"rpm": rpm, "v_m_s": perf.v_m_s.tolist(), "thrust_N": perf.thrust_N.tolist(),
           "torque_Nm": perf.torque_Nm.tolist(), "power_W": perf.power_W.tolist(), "ct": perf.ct.tolist(),
           "cp": perf.cp.tolist(), "converged": perf.converged.tolist(), "zero_thrust_v_m_s": v0, "apc": None,
           "propeller": rotor.name, "notes": _dedupe(perf.warnings)}
    if apc is not None:
        va, ta, qa = apc["v_m_s"], apc["thrust_N"], apc["torque_Nm"]
        inside = (perf.v_m_s >= va[0] - 1e-9) & (perf.v_m_s <= va[-1] + 1e-9)
        ti = np.where(inside, np.interp(perf.v_m_s, va, ta), np.nan)
        qi = np.where(inside, np.interp(perf.v_m_s, va, qa), np.nan)
        out["apc"] = {"source": f"APC, thesis Table {'D.1' if rpm < 1500 else 'D.2'} ({rpm:g} rpm)",
                      "v_m_s": va.tolist(), "thrust_N": ta.tolist(), "torque_Nm": qa.tolist(),
                      "thrust_at_v_N": [None if not np.isfinite(x) else float(x) for x in ti],
                      "torque_at_v_Nm": [None if not np.isfinite(x) else float(x) for x in qi],
                      "zero_thrust_v_m_s": float(va[np.argmin(np.abs(ta))]) if np.min(np.abs(ta)) < 1e-6 else None}
    out["_rotor"] = rotor
    out["_opts"] = opts
    out["_omega"] = omega
    return out


def _dedupe(warnings) -> list:
    """Collapse per-airspeed notes ('V = x m/s: text') into 'text (at n airspeeds)'."""
    seen: dict = {}
    for w in warnings:
        body = w.split(": ", 1)[1] if w.startswith("V = ") else w
        key = body.split(" at ")[0]
        seen.setdefault(key, [body, 0])
        seen[key][1] += 1
    return [f"{b} (at {n} airspeed{'s' if n > 1 else ''}; first shown)" if n > 1 else b for b, n in seen.values()]


def _zero_thrust(rotor, perf, omega, air, opts):
    """Airspeed where thrust vanishes (root-finding between the grid points that bracket it)."""
    from scipy.optimize import brentq

    from ...predictions.bemt import OperatingPoint, solve_bemt

    T = perf.thrust_N
    idx = np.nonzero((T[:-1] > 0) & (T[1:] <= 0))[0]
    if not len(idx):
        return None
    i = int(idx[0])
    if T[i + 1] == 0:
        return float(perf.v_m_s[i + 1])

    def f(v):
        op = OperatingPoint(v, omega, air.density_kg_m3, air.speed_of_sound_m_s, air.kinematic_viscosity_m2_s)
        return solve_bemt(rotor, op, None, **opts).thrust_N

    return float(brentq(f, perf.v_m_s[i], perf.v_m_s[i + 1], xtol=1e-4))


def plot_propeller(table: dict, out_dir: str | Path, title: str = "") -> list[Path]:
    """PNG figures: thrust/torque vs V (BEMT, APC) and the spanwise inflow at three airspeeds."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ...predictions.bemt import OperatingPoint, solve_bemt

    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise ConfigError("--plot", str(out), "a folder that can be created and written", err.strerror) from err
    rpm = table["rpm"]
    v = np.array(table["v_m_s"])
    files = []

    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    ax[0].plot(v, table["thrust_N"], "-", lw=2, label="BEMT (this model)")
    ax[1].plot(v, table["torque_Nm"], "-", lw=2, label="BEMT (this model)")
    apc = table["apc"]
    if apc is not None:
        ax[0].plot(apc["v_m_s"], apc["thrust_N"], "o", ms=4, mfc="none", label=apc["source"])
        ax[1].plot(apc["v_m_s"], apc["torque_Nm"], "o", ms=4, mfc="none", label=apc["source"])
        if abs(rpm - 2000) < 0.5:
            va = np.array(apc["v_m_s"])
            ax[0].fill_between(va, 0.85 * np.array(apc["thrust_N"]), 1.15 * np.array(apc["thrust_N"]),
                               color="C1", alpha=0.12, label="APC +-15 %")
            ax[1].fill_between(va, 0.85 * np.array(apc["torque_Nm"]), 1.15 * np.array(apc["torque_Nm"]),
                               color="C1", alpha=0.12, label="APC +-15 %")
    if table["zero_thrust_v_m_s"] is not None:
        ax[0].axvline(table["zero_thrust_v_m_s"], color="C0", ls=":", lw=1)
        ax[0].annotate(f"T = 0 at {table['zero_thrust_v_m_s']:.2f} m/s", (table["zero_thrust_v_m_s"], 0),
                       textcoords="offset points", xytext=(-110, 12), fontsize=8)
    for a, lab in zip(ax, ("thrust [N]", "shaft torque [N.m]")):
        a.axhline(0, color="k", lw=0.6)
        a.set_xlabel("tunnel airspeed V [m/s]")
        a.set_ylabel(lab)
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    fig.suptitle(f"{title} {table['propeller']} at {rpm:g} rpm: thrust and torque against airspeed".strip())
    fig.tight_layout()
    f1 = out / "propeller_thrust_torque.png"
    fig.savefig(f1, dpi=110)
    plt.close(fig)
    files.append(f1)

    rotor, opts, omega = table["_rotor"], table["_opts"], table["_omega"]
    v0 = table["zero_thrust_v_m_s"] or float(v[-1])
    speeds = sorted({0.0, round(0.5 * v0, 2), round(0.85 * v0, 2)})
    r = np.linspace(rotor.r_root_m, rotor.radius_m, 120)
    fig, ax = plt.subplots(2, 2, figsize=(11, 7), sharex=True)
    for vi in speeds:
        res = solve_bemt(rotor, OperatingPoint(vi, omega), r, **opts)
        inf = res.inflow
        gam = rotor.twist_at(r, vi, omega)
        x = r / rotor.radius_m
        lab = f"V = {vi:g} m/s (T = {res.thrust_N:.2f} N)"
        ax[0, 0].plot(x, np.degrees(inf.phi_rad), label=lab)
        ax[0, 1].plot(x, np.degrees(gam - inf.phi_rad), label=lab)
        ax[1, 0].plot(x, inf.axial_induced_m_s, label=f"V_a, V = {vi:g}")
        ax[1, 0].plot(x, inf.tangential_induced_m_s, "--", color=ax[1, 0].lines[-1].get_color(), label=f"V_t, V = {vi:g}")
        ax[1, 1].plot(x, inf.cl, label=lab)
    ax[0, 0].plot(x, np.degrees(rotor.twist_at(r, 0.0, omega)), "k:", lw=1, label="blade angle gamma (chord line)")
    if rotor.airfoil is not None and hasattr(rotor.airfoil, "alpha_range_rad"):
        lo, hi = rotor.airfoil.alpha_range_rad()
        if math.isfinite(hi):
            ax[0, 1].axhline(math.degrees(hi), color="r", lw=0.8, ls=":", label="polar table edge (clamped beyond)")
    lo_f, hi_f = opts["r_min_fraction"], opts["r_max_fraction"]
    for a in ax.ravel():
        a.axvspan(rotor.r_root_m / rotor.radius_m, lo_f, color="0.85", alpha=0.5, lw=0)
        a.axvspan(hi_f, 1.0, color="0.85", alpha=0.5, lw=0)
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    ax[0, 0].set_ylabel("inflow angle phi_0 [deg]")
    ax[0, 1].set_ylabel("angle of attack gamma - phi_0 [deg]")
    ax[1, 0].set_ylabel("induced velocity [m/s]")
    ax[1, 1].set_ylabel("section lift coefficient Cl [-]")
    ax[1, 0].set_xlabel("r / R   (grey: induced velocities held, BEMT not solved)")
    ax[1, 1].set_xlabel("r / R")
    fig.suptitle(f"{table['propeller']} at {rpm:g} rpm: spanwise BEMT inflow")
    fig.tight_layout()
    f2 = out / "propeller_spanwise_inflow.png"
    fig.savefig(f2, dpi=110)
    plt.close(fig)
    files.append(f2)
    return files


def run(args) -> int:
    if args.plot:
        output_dir(args.plot, "--plot")
    rig = load_rig(args.config, args.overrides)
    table = propeller_table(rig, args.rpm, None, args)
    files = plot_propeller(table, args.plot, title="") if args.plot else []
    if args.json:
        print(json.dumps({k: v for k, v in table.items() if not k.startswith("_")}, indent=1))
        return 0
    rotor = table["_rotor"]
    opts = table["_opts"]
    print(f"rig {rig.name}: {table['propeller'] or 'propeller'} ({rotor.n_blades} blades, R = {rotor.radius_m:.3f} m) "
          f"at {table['rpm']:g} rpm")
    print(f"BEMT (Ning's method) solved from {opts['r_min_fraction']:.2f} R to {opts['r_max_fraction']:.2f} R, "
          f"tip loss {'on' if opts['tip_loss'] else 'off'}, hub loss {'on' if opts['hub_loss'] else 'off'}, "
          f"induced velocities {'on' if opts['induced'] else 'off'}")
    apc = table["apc"]
    head = f"{'V m/s':>7} {'thrust N':>9} {'torque N.m':>11} {'power W':>8}"
    if apc is not None:
        head += f" | {'APC thrust':>10} {'dT %':>6} {'APC torque':>10} {'dQ %':>6}"
    print(head)
    for i, vi in enumerate(table["v_m_s"]):
        line = f"{vi:7.2f} {table['thrust_N'][i]:9.3f} {table['torque_Nm'][i]:11.4f} {table['power_W'][i]:8.2f}"
        if apc is not None:
            ta, qa = apc["thrust_at_v_N"][i], apc["torque_at_v_Nm"][i]
            if ta is None:
                line += f" | {'-':>10} {'':>6} {'-':>10} {'':>6}"
            else:
                dt = f"{100 * (table['thrust_N'][i] / ta - 1):+6.1f}" if abs(ta) > 0.05 else f"{'':>6}"
                dq = f"{100 * (table['torque_Nm'][i] / qa - 1):+6.1f}" if abs(qa) > 1e-3 else f"{'':>6}"
                line += f" | {ta:10.3f} {dt} {qa:10.3f} {dq}"
        if not table["converged"][i]:
            line += "  (BEMT: stations without a root, see notes)"
        print(line)
    v0 = table["zero_thrust_v_m_s"]
    msg = f"\nzero thrust (windmilling) at V = {v0:.2f} m/s" if v0 is not None else "\nthrust does not vanish in this airspeed range"
    if apc is not None and apc["zero_thrust_v_m_s"] is not None:
        msg += f"; APC: {apc['zero_thrust_v_m_s']:.2f} m/s"
    print(msg)
    if apc is not None:
        print(f"APC data: {apc['source']}, interpolated linearly at these airspeeds")
    if table["notes"]:
        print("notes:")
        for n in table["notes"]:
            print(f"  - {n}")
    if files:
        print("figures: " + ", ".join(str(f) for f in files))
    return 0
