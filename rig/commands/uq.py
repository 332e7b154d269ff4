"""``whirl uq``: Monte-Carlo uncertainty of the flutter speed V_crit, with Sobol' sensitivities."""

from __future__ import annotations

import json
import math

from ._common import (add_executor_arguments, add_rig_arguments, add_speed_arguments, model_options, run_study,
                      study_exit_code)

#: the default airspeed grid of ``whirl uq``: the rig's range up to 1.5 times its top, at 0.25 m/s (V_crit
#: is found by root-finding between grid points, so the step only needs to follow the modes)
V_MAX_SCALE = 1.5
V_STEP_M_S = 0.25


def configure(p):
    p.description = ("Propagate the uncertainty of rig inputs to the flutter speed: V_crit quantiles, the "
                     "probability of flutter below given speeds, the whirl frequencies' spread and the Sobol' "
                     "indices of V_crit per input (Saltelli's design). Inputs from --vary, an uncertainty "
                     "file (default: the packaged one named like the rig, if any) and a calibration's "
                     "covariance (correlated).")
    add_rig_arguments(p)
    p.add_argument("--samples", type=int, default=512, metavar="N",
                   help="model runs, about (Saltelli's design: N // (inputs + 2) base samples; default 512)")
    p.add_argument("--vary", action="append", default=[], metavar="KEY=DIST",
                   help="an uncertain rig key: normal:S[%%], uniform:H[%%], uniform:LO:HI or lognormal:C[%%] "
                        "(S std, H half-width, C coefficient of variation; %% relative to the rig's value), "
                        "e.g. pylon.material.young_Pa=lognormal:12%%; keys joined by commas are set together")
    p.add_argument("--inputs", metavar="FILE",
                   help="uncertainty file (YAML 'inputs:' key -> DIST) or a packaged name (flexible_pylon); "
                        "'none' for --vary only")
    p.add_argument("--correlated", metavar="CALIBRATION.json",
                   help="correlated normal inputs from a calibration's fitted values and covariance "
                        "(whirl calibrate --json)")
    p.add_argument("--below", type=float, action="append", default=[], metavar="M_S",
                   help="report P(V_crit < M_S) (repeatable; default: the rig's free_stream_max_m_s)")
    p.add_argument("--seed", type=int, default=0, help="seed of the scrambled Sobol' sequence (default 0)")
    add_speed_arguments(p, v_max_help=f"{V_MAX_SCALE:g} x the rig's free_stream_max_m_s; --v-step default "
                                      f"{V_STEP_M_S:g}")
    p.add_argument("--rigid-blades", action="store_true", help="use the rigid-blade model (much faster)")
    add_executor_arguments(p)
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the summary")
    p.add_argument("--plot", metavar="DIR", help="write uq.png (V_crit distribution, Sobol' indices) to DIR")


def _input_specs(args, base) -> dict:
    from ...base.config import packaged_file
    from ..studies.uq import load_uncertainty_file, parse_vary

    from ...base.errors import ConfigError

    specs: dict = {}
    name = args.inputs
    if name is None and not args.vary and not args.correlated:
        name = base.rig().name                     # the packaged file of this rig, if there is one
        try:
            packaged_file(name, "whirlrig.rig.studies", "uncertainty", "uncertainty file")
        except ConfigError:
            raise ConfigError("--vary", "KEY=DIST", f"uncertain inputs: --vary, --inputs FILE or --correlated "
                              f"(no packaged uncertainty file for rig '{name}')", None) from None
    if name is not None and name != "none":
        specs.update(load_uncertainty_file(packaged_file(name, "whirlrig.rig.studies", "uncertainty",
                                                         "uncertainty file")))
    specs.update(parse_vary(args.vary))            # --vary wins over the file
    return specs


def build_study(args):
    """The :class:`~whirlrig.rig.studies.spec.MonteCarlo` study of the command line."""
    import numpy as np

    from ...base.errors import ConfigError
    from ..studies import MonteCarlo, RigBase
    from ..studies.uq import calibration_inputs, resolve_inputs
    from .sweep import base_with_rpm

    specs = _input_specs(args, RigBase.load(args.config, args.overrides))
    keys = [k.strip() for key in specs for k in key.split(",")]
    base = base_with_rpm(args, keys)
    inputs = resolve_inputs(base, specs, "--vary")
    groups = [u.key for u in inputs]
    corr = np.eye(len(inputs))
    if args.correlated:
        cal, cal_corr = calibration_inputs(args.correlated)
        clash = sorted(set(keys) & {u.key for u in cal})
        if clash:
            raise ConfigError("--correlated", clash[0], "a key either in --vary/--inputs or in the calibration", None)
        n0 = len(inputs)
        inputs = inputs + cal
        groups += ["calibration"] * len(cal)
        big = np.eye(len(inputs))
        big[:n0, :n0] = corr
        big[n0:, n0:] = cal_corr
        corr = big
    n_groups = len(set(groups))
    if args.samples < 2 * (n_groups + 2):
        raise ConfigError("--samples", "samples", f"at least {2 * (n_groups + 2)} runs for {n_groups} inputs "
                          f"(2 base samples of {n_groups + 2} runs)", args.samples)
    rig = base.rig()
    below = tuple(args.below) or (float(rig.operating.free_stream_max_m_s),)
    options = model_options(args, v_max_scale=V_MAX_SCALE)
    if options.v_step_m_s is None:
        from dataclasses import replace

        options = replace(options, v_step_m_s=V_STEP_M_S)
    study = MonteCarlo(base, tuple(inputs), args.samples // (n_groups + 2), args.seed,
                       None if np.allclose(corr, np.eye(len(inputs))) else corr, tuple(groups), below, options)
    study.check()
    return study


def run(args) -> int:
    from ..studies.uq import sample_inputs, uq_result
    from ._paths import output_dir

    if args.plot:
        output_dir(args.plot, "--plot")
    study = build_study(args)
    X, items = sample_inputs(study)
    run_ = run_study(study, args, "uq", items=items)
    out = uq_result(study, run_, X)
    out["rig"] = study.base.rig().name
    files = plot_uq(out, args.plot) if args.plot and run_.done > 1 else []
    if args.json:
        print(json.dumps(out, indent=1, allow_nan=False))
    else:
        _print(out)
        if files:
            print("figures: " + ", ".join(str(f) for f in files))
    n = len(items) - 1
    return study_exit_code(run_, "uq", label=lambda i: "nominal" if i == n else f"run {i}")


def _fmt(v, unit="") -> str:
    return "-" if v is None else f"{v:.2f}{unit}"


def _print(out: dict) -> None:
    d, vc, rng = out["design"], out["v_crit"], out["v_range_m_s"]
    print(f"whirl uq: {out['rig']}, {out['model']} model, {out['rotor_speed_rpm']:g} rpm, {rng[0]:g}-{rng[1]:g} m/s; "
          f"{len(out['inputs'])} inputs, {d['model_runs']} runs (Saltelli, N = {d['base_samples']}, seed {d['seed']})")
    for u in out["inputs"]:
        dist = u["distribution"]
        print(f"  {u['key']:<58} {u['spec']:<22} mean {dist['mean']:.4g}, std {dist['std']:.3g}")
    q = vc["quantiles_m_s"]
    nominal = out["nominal"] or {}
    print(f"V_crit: nominal {_fmt(nominal.get('v_crit_m_s'), ' m/s')}; median {_fmt(q.get('0.5'))}, "
          f"90 % interval {_fmt(q.get('0.05'))} to {_fmt(q.get('0.95'))} m/s ({vc['runs']} runs; "
          f"{vc['no_crossing_stable']} stable to {rng[1]:g} m/s, {vc['unstable_at_lowest_speed']} unstable at {rng[0]:g})")
    for b in out["flutter_probability"]:
        print(f"P(V_crit < {b['below_m_s']:g} m/s) = {b['probability']:.3f} +- {b['std']:.3f}")
    f = out["frequency_hz"]
    for name, label in (("backward_at_v_min", "backward whirl"), ("forward_at_v_min", "forward whirl")):
        s = f[name]
        if s.get("n"):
            print(f"{label} at {rng[0]:g} m/s: {s['mean']:.3f} Hz, std {s['std']:.3f} Hz "
                  f"(5-95 %: {s['quantiles']['0.05']:.3f}-{s['quantiles']['0.95']:.3f} Hz)")
    so = out["sobol"]
    if "skipped" in so:
        print(f"Sobol' indices: not computed ({so['skipped']})")
        return
    print("Sobol' indices of V_crit (95 % intervals):      first order        total")
    for g, s1, c1, st, ct in zip(so["groups"], so["S1"], so["S1_conf95"], so["ST"], so["ST_conf95"]):
        print(f"  {g:<44} {s1:6.3f} +- {c1:5.3f}   {st:6.3f} +- {ct:5.3f}")


def plot_uq(out: dict, directory: str) -> list:
    """uq.png: histogram of V_crit with its quantiles and P(V_crit < v), and the Sobol' indices."""
    from pathlib import Path

    import numpy as np

    from ..plotting import figure

    vc = np.array([v for v in out["samples"]["v_crit_m_s"] if v is not None], dtype=float)
    fig, (ax, bx) = figure(1, 2, figsize=(11, 4.2))
    if vc.size:
        ax.hist(vc, bins=min(40, max(10, int(math.sqrt(vc.size)))), color="0.6", density=True)
        q = out["v_crit"]["quantiles_m_s"]
        for p, style in (("0.05", ":"), ("0.5", "-"), ("0.95", ":")):
            if q.get(p) is not None:
                ax.axvline(q[p], color="k", linestyle=style, label=f"{float(p) * 100:g} %: {q[p]:.2f} m/s")
        nominal = (out["nominal"] or {}).get("v_crit_m_s")
        if nominal is not None:
            ax.axvline(nominal, color="tab:red", label=f"nominal {nominal:.2f} m/s")
    ax.set_xlabel("flutter speed V_crit [m/s]")
    ax.set_ylabel("probability density [s/m]")
    ax.set_title(f"{out['rig']}: V_crit over {out['design']['model_runs']} runs ({out['model']})", fontsize=9)
    ax.legend(fontsize=8)
    so = out["sobol"]
    if "skipped" not in so:
        y = np.arange(len(so["groups"]))
        bx.barh(y - 0.2, so["S1"], 0.4, xerr=so["S1_conf95"], label="first order S1")
        bx.barh(y + 0.2, so["ST"], 0.4, xerr=so["ST_conf95"], label="total ST")
        bx.set_yticks(y, [g.split(",")[0].split(".")[-1] + ("+" if "," in g else "") for g in so["groups"]], fontsize=7)
        bx.set_xlabel("Sobol' index of V_crit")
        bx.legend(fontsize=8)
    else:
        bx.text(0.5, 0.5, "Sobol' indices not computed:\n" + so["skipped"], ha="center", va="center", wrap=True,
                fontsize=8, transform=bx.transAxes)
    path = Path(directory) / "uq.png"
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130, bbox_inches="tight")
    import matplotlib.pyplot as plt

    plt.close(fig)
    return [path]
