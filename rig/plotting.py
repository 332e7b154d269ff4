"""Figures a test engineer looks at (matplotlib, Agg backend, PNG files).

Kept out of the pure cores: ``predictions`` and ``analysis`` return dataclasses,
this module draws them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["plot_prediction", "plot_sweep", "plot_blade_deformation", "figure"]

COLORS = {"backward": "#c0392b", "forward": "#2471a3"}


def figure(*args, **kw):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(*args, **kw)
    return fig, ax


def _save(fig, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130, bbox_inches="tight")
    import matplotlib.pyplot as plt

    plt.close(fig)
    return path


def _mark_vcrit(ax, pred):
    for m in pred.modes:
        if m.v_crit_m_s is not None:
            ax.axvline(m.v_crit_m_s, color=COLORS[m.name], ls="--", lw=1)
            ax.annotate(f"V_crit = {m.v_crit_m_s:.2f} m/s", (m.v_crit_m_s, 0.97), xycoords=("data", "axes fraction"),
                        rotation=90, va="top", ha="right", fontsize=8, color=COLORS[m.name])


def plot_prediction(pred, outdir, title: str = "") -> list[Path]:
    """Frequency and damping ratio against airspeed (V_crit marked), real part, and root locus."""
    out = Path(outdir)
    files = []
    fig, axes = figure(3, 1, figsize=(7.5, 9), sharex=True)
    for m in pred.modes:
        c = COLORS[m.name]
        axes[0].plot(m.v_m_s, m.frequency_hz, color=c, label=f"{m.name} whirl")
        axes[1].plot(m.v_m_s, 100 * m.damping_ratio, color=c)
        axes[2].plot(m.v_m_s, m.real_part_1_s, color=c)
    axes[0].set_ylabel("frequency [Hz]")
    axes[1].set_ylabel("damping ratio [%]")
    axes[2].set_ylabel("real part sigma [1/s]")
    axes[1].axhline(0, color="k", lw=0.8)
    axes[2].axhline(0, color="k", lw=0.8)
    axes[2].set_xlabel("airspeed V [m/s]")
    for ax in axes:
        ax.grid(alpha=0.3)
        _mark_vcrit(ax, pred)
    axes[0].legend(loc="best")
    vc = f", V_crit = {pred.v_crit_m_s:.2f} m/s ({pred.critical_mode})" if pred.v_crit_m_s is not None else ", no flutter in range"
    axes[0].set_title(f"{title}: {pred.model} model, {pred.rotor_speed_rpm:g} rpm{vc}")
    files.append(_save(fig, out / "whirl_modes_vs_airspeed.png"))

    fig, ax = figure(figsize=(7, 6))
    lam = pred.all_eigenvalues
    sel = lam.imag > 0
    ax.scatter(lam.real[sel], lam.imag[sel] / (2 * np.pi), s=3, color="0.75", label="all modes")
    for m in pred.modes:
        sc = ax.scatter(m.real_part_1_s, m.frequency_hz, c=m.v_m_s, cmap="viridis", s=12, marker="o")
        ax.annotate(m.name, (m.real_part_1_s[-1], m.frequency_hz[-1]), fontsize=9, color=COLORS[m.name])
    fig.colorbar(sc, ax=ax, label="airspeed V [m/s]")
    ax.axvline(0, color="k", lw=0.8)
    fmax = max(float(np.max(m.frequency_hz)) for m in pred.modes)
    ax.set_ylim(0, 1.6 * fmax)
    wr = np.concatenate([m.real_part_1_s for m in pred.modes])
    lo, hi = min(wr.min() * 1.3, -0.1), max(wr.max() * 1.5, 0.1)
    ax.set_xlim(lo, hi + 0.25 * (hi - lo))
    ax.set_xlabel("real part sigma [1/s]  (right of 0: unstable)")
    ax.set_ylabel("frequency [Hz]")
    ax.set_title(f"{title}: root locus over {pred.v_m_s[0]:g}-{pred.v_m_s[-1]:g} m/s")
    ax.grid(alpha=0.3)
    files.append(_save(fig, out / "root_locus.png"))
    files.append(_plot_whirl_nature(pred, out / "phase_and_amplitude_ratio.png", title))
    files.append(_plot_work(pred, out / "aero_work_and_power.png", title))
    files.append(_plot_orbits(pred, out / "pylon_tip_orbits.png", title))
    return files


def _plot_whirl_nature(pred, path, title):
    """Phase Delta and amplitude ratio R against V (thesis Figures 4.16, 4.21)."""
    fig, axes = figure(2, 1, figsize=(7.5, 6), sharex=True)
    for m in pred.modes:
        axes[0].plot(m.v_m_s, m.phase_deg, color=COLORS[m.name], label=f"{m.name} whirl")
        axes[1].plot(m.v_m_s, m.amplitude_ratio, color=COLORS[m.name])
    axes[0].set_ylabel("phase Delta = lag of yaw behind pitch [deg]")
    axes[0].set_ylim(-180, 180)
    axes[0].set_yticks([-180, -90, 0, 90, 180])
    axes[1].set_ylabel("amplitude ratio R = |psi| / (|theta| + |psi|)")
    axes[1].set_ylim(0, 1)
    axes[1].set_xlabel("airspeed V [m/s]")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].legend()
    axes[0].set_title(f"{title}: whirl nature (+90 deg backward, -90 deg forward; R = 0.5 circular)")
    return _save(fig, path)


def _plot_work(pred, path, title):
    """Aerodynamic work and mean power per cycle (eq. 3.144-3.146; thesis Figures 4.15, 4.19)."""
    fig, axes = figure(2, 1, figsize=(7.5, 6), sharex=True)
    for m in pred.modes:
        axes[0].plot(m.v_m_s, m.aero_work_J, color=COLORS[m.name], label=f"{m.name} whirl")
        axes[1].plot(m.v_m_s, m.aero_power_W, color=COLORS[m.name])
    axes[0].set_ylabel("work per cycle W_a [J / rad^2]")
    axes[1].set_ylabel("mean power P_a [W / rad^2]")
    axes[1].set_xlabel("airspeed V [m/s]")
    for ax in axes:
        ax.axhline(0, color="k", lw=0.8)
        ax.grid(alpha=0.3)
        _mark_vcrit(ax, pred)
    axes[0].legend()
    axes[0].set_title(f"{title}: aerodynamic work on the whirl modes (> 0: the flow feeds the mode)")
    return _save(fig, path)


def _plot_orbits(pred, path, title, cycles: int = 20):
    """Pylon-tip orbit of each whirl mode at the highest airspeed, seen from the front (Figures 4.17, 4.22).

    The tip position seen from the front (screen right, up) is (L psi, L theta); the mode is drawn
    from its eigenvalue, phase and amplitude ratio, normalised to a unit pitch amplitude at t = 0.
    """
    fig, axes = figure(1, len(pred.modes), figsize=(5.2 * len(pred.modes), 5.2))
    for ax, m in zip(np.atleast_1d(axes), pred.modes):
        lam = m.eigenvalue[-1]
        w, s = lam.imag, lam.real
        R = m.amplitude_ratio[-1]
        dl = np.radians(m.phase_deg[-1])
        t = np.linspace(0, cycles * 2 * np.pi / w, 4000)
        env = np.exp(s * t)
        th = env * np.cos(w * t)
        ps = env * (R / (1 - R)) * np.cos(w * t - dl)
        ax.plot(ps, th, color=COLORS[m.name], lw=0.9)
        ax.plot(ps[0], th[0], "ko", ms=4)
        k = max(3, len(t) // (cycles * 10))
        ax.annotate("", xy=(ps[k], th[k]), xytext=(ps[0], th[0]),
                    arrowprops=dict(arrowstyle="->", color="k", lw=1.5))
        lim = 1.05 * max(np.abs(ps).max(), np.abs(th).max())
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_aspect("equal")
        ax.axhline(0, color="0.7", lw=0.6)
        ax.axvline(0, color="0.7", lw=0.6)
        state = "growing" if s > 0 else "decaying"
        ax.set_title(f"{m.name} whirl at {m.v_m_s[-1]:g} m/s: {m.frequency_hz[-1]:.2f} Hz, {state}\n"
                     f"({cycles} cycles; propeller turns counter-clockwise)", fontsize=9)
        ax.set_xlabel("yaw  L psi  [normalised]  (tip to the right seen from the front)")
        ax.set_ylabel("pitch  L theta  [normalised]  (tip up)")
    fig.suptitle(f"{title}: pylon-tip orbits seen from the front")
    return _save(fig, path)


def plot_sweep(result: dict, outdir, title: str = "") -> list[Path]:
    """V_crit against the swept parameter (thesis Figure 4.12)."""
    x = np.array(result["values"])
    vc = np.array([np.nan if v is None else v for v in result["v_crit_m_s"]], dtype=float)
    fig, ax = figure(figsize=(7, 4.5))
    ax.plot(x, vc, "o-", color=COLORS["backward"], label="V_crit")
    sr = np.array([np.nan if v is None else v for v in result["backward_max_real_part_1_s"]], dtype=float)
    stable = np.isnan(vc) & (sr < 0)           # a missing point (NaN) is neither
    if stable.any():
        ranges = result.get("v_range_m_s_per_point") or [result["v_range_m_s"]] * len(x)
        hi = np.array([r[1] if r is not None else np.nan for r in ranges], dtype=float)
        ax.scatter(x[stable], hi[stable], marker="^", color="0.4", label="stable up to the top of the range")
    ax.set_xlabel(result["param"])
    ax.set_ylabel("flutter speed V_crit [m/s]")
    rpm = result["rotor_speed_rpm"]
    speed = f"{rpm:g} rpm" if rpm is not None else "rotor speed per point"
    ax.set_title(f"{title}: V_crit against {result['param']} ({result['model']}, {speed})")
    ax.grid(alpha=0.3)
    ax.legend()
    return [_save(fig, Path(outdir) / "vcrit_sweep.png")]


def plot_blade_deformation(deformation, path, title: str = "", exaggeration: float | None = None) -> Path:
    """Deformed blades of a mode in the three planes of R2 and the torsion along the blade
    (thesis Figure 4.23; arrays from ``predictions.deformation.blade_deformation``).

    The deformation is drawn exaggerated (largest |h|, |w|, |v| = 15 % of the tip radius unless
    ``exaggeration`` is given); the torsion panel is in degrees of the chosen normalisation.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    d = deformation
    r = d.r_m
    R = float(r[-1])
    peak = max(float(np.max(np.abs(d.h_m))), float(np.max(np.abs(d.w_m))), float(np.max(np.abs(d.v_m)))) or 1.0
    k = exaggeration if exaggeration is not None else 0.15 * R / peak
    ca, sa = np.cos(d.alpha_rad)[:, None], np.sin(d.alpha_rad)[:, None]
    x2 = -k * d.v_m
    y2 = -k * d.h_m * ca + (r[None, :] + k * d.w_m) * sa
    z2 = k * d.h_m * sa + (r[None, :] + k * d.w_m) * ca
    y0, z0 = r[None, :] * sa, r[None, :] * ca
    fig, axs = plt.subplots(2, 2, figsize=(9, 8))
    planes = [(axs[0, 0], (x2, z2), (0 * z0, z0), ("x2 [m]", "z2 [m]")),
              (axs[0, 1], (y2, z2), (y0, z0), ("y2 [m]", "z2 [m]")),
              (axs[1, 0], (x2, y2), (0 * y0, y0), ("x2 [m]", "y2 [m]"))]
    colors = ["#c0392b", "#2471a3", "#27ae60", "#8e44ad", "#d35400", "#16a085"]
    for ax, (a, b), (a0, b0), (la, lb) in planes:
        for n in range(a.shape[0]):
            c = colors[n % len(colors)]
            ax.plot(a0[n], b0[n], color="0.6", lw=1, ls="--")
            ax.plot(a[n], b[n], color=c, lw=2, label=f"blade {n + 1}")
        ax.set_xlabel(la)
        ax.set_ylabel(lb)
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    axs[0, 0].legend(fontsize=8)
    ax = axs[1, 1]
    for n in range(d.theta_t_rad.shape[0]):
        ax.plot(r, np.degrees(d.theta_t_rad[n]), color=colors[n % len(colors)], lw=2, label=f"blade {n + 1}")
    ax.set_xlabel("r [m]")
    ax.set_ylabel("torsion theta_t [deg]")
    ax.grid(alpha=0.3)
    fig.suptitle((title + ": " if title else "") + f"blade deformation at t = {d.t_s:g} s "
                 f"(deflections x{k:.3g}, dashed: undeformed)", fontsize=10)
    return _save(fig, Path(path))
