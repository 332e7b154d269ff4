"""Figures and reports of the offline post-processing (``whirl analyze``, ``whirl calibrate``).

Kept out of the pure cores: :mod:`whirlrig.analysis` and :mod:`whirlrig.predictions`
return dataclasses; the commands collect them; this module draws them
(matplotlib, Agg backend, PNG) and writes a Markdown report (and optionally
HTML) that embeds the PNGs.

Figures of ``whirl analyze`` (what a test engineer looks at after a run)

* ``modes_vs_speed.png`` - frequency, damping ratio and decay rate of the
  identified backward and forward whirl modes against the measured tunnel
  speed (error bars: one standard deviation), the predicted curves, the
  decay-rate trend and the Zimmerman-Weissenburger flutter margin with the
  extrapolated V_crit and its interval;
* ``spectrogram.png`` - pitch and yaw acceleration spectrograms over the run
  in the whirl band, the acquisition windows marked;
* ``whirl_orbits.png`` - the pylon-tip orbit (pitch against yaw, seen from the
  front) over a few cycles of each mode, band-passed around it, with the sense
  of motion;
* ``run_overview.png`` - the procedure's states as coloured bands, the
  interlock trip and the SAFE moment as vertical lines, rotor speed, tunnel
  speed (and set point) and the whirl-band pylon accelerations against time.

Figures of ``whirl calibrate``: ``calibration.png`` (ground-test frequencies
and damping against rotor speed, model before and after the fit).
"""

from __future__ import annotations

import html as _html
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np

from .plotting import COLORS, figure

__all__ = [
    "plot_modes_vs_speed", "plot_spectrogram", "plot_orbits", "plot_run_overview", "run_timeline", "RunTimeline",
    "write_analysis_report",
    "plot_calibration", "write_calibration_report", "render_markdown", "render_html", "orbit_sense",
]

OTHER = "0.55"          # colour of the poles that were not selected as the backward/forward estimate
RUN = "#7d3c98"         # the run's own (online) results
EXTRAP = "#117a65"      # extrapolation
WINDOW_SHADES = ("#f4d03f", "#85c1e9")


def _save(fig, path: Path) -> Path:
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130, bbox_inches="tight")
    plt.close(fig)
    return path


def _finite(x) -> bool:
    return x is not None and isinstance(x, (int, float, np.floating)) and math.isfinite(float(x))


def _std(x) -> float:
    return float(x) if _finite(x) else 0.0


# ============================================================================ modes against speed

def _wind_steps(res):
    from .recording import TUNNEL_OFF_M_S

    return [s for s in res.steps if s.record.v_m_s >= TUNNEL_OFF_M_S]


def plot_modes_vs_speed(res, path) -> Path | None:
    """Frequency, damping ratio, decay rate and flutter margin against tunnel speed (module docstring).

    Returns None when the recording holds fewer than two tunnel speeds (e.g. a ground test).
    """
    steps = _wind_steps(res)
    if len({round(s.record.v_m_s, 1) for s in steps}) < 2:
        return None
    ex = res.extrapolation
    fig, axes = figure(4, 1, figsize=(8.0, 12.5), sharex=True, gridspec_kw={"height_ratios": [1, 1.2, 1, 0.9]})
    ax_f, ax_z, ax_s, ax_F = axes
    # --- predicted curves
    pred = res.prediction
    if pred is not None:
        for m in pred.modes:
            c = COLORS.get(m.name, "k")
            lab = f"predicted {m.name} ({res.model_name}, {res.prediction_rpm:.0f} rpm)"
            ax_f.plot(m.v_m_s, m.frequency_hz, color=c, lw=1.5, alpha=0.8, label=lab)
            ax_z.plot(m.v_m_s, 100 * m.damping_ratio, color=c, lw=1.5, alpha=0.8)
            ax_s.plot(m.v_m_s, m.real_part_1_s, color=c, lw=1.5, alpha=0.8)
    # --- measured: the selected estimate per tag with +-1 std, the other poles in grey
    done_other = done_run = False
    labelled = set()
    for s in steps:
        v = s.record.v_m_s
        held = s.record.held
        for m in s.modes:
            chosen = next((k for k, sm in s.selected.items() if sm is m), None)
            if chosen is None or held:
                ax_f.plot(v, m.frequency_hz, "o", ms=3.5, color=OTHER, mfc="none",
                          label=None if done_other else "other identified poles / held windows")
                ax_z.plot(v, 100 * m.damping_ratio, "o", ms=3.5, color=OTHER, mfc="none")
                done_other = True
                continue
            c = COLORS.get(chosen, "k")
            lab = None if chosen in labelled else f"identified {chosen} (+-1 std)"
            labelled.add(chosen)
            ax_f.errorbar(v, m.frequency_hz, yerr=_std(m.frequency_std_hz), fmt="o", ms=5, color=c, capsize=3, label=lab)
            ax_z.errorbar(v, 100 * m.damping_ratio, yerr=100 * _std(m.damping_ratio_std), fmt="o", ms=5, color=c, capsize=3)
            lam = m.decay_rate_1_s
            # std of sigma = -zeta w / sqrt(1 - zeta^2) (first order in the two stds)
            w = 2 * math.pi * m.frequency_hz
            z = m.damping_ratio
            ss = math.hypot(w / (1 - z * z) ** 1.5 * _std(m.damping_ratio_std),
                            2 * math.pi * z / math.sqrt(1 - z * z) * _std(m.frequency_std_hz))
            ax_s.errorbar(v, lam, yerr=ss, fmt="o", ms=5, color=c, capsize=3)
        # the run's own (online) result of this window
        for rm in (s.run or {}).get("modes", []):
            if rm.get("frequency_hz") is None or rm.get("damping_ratio") is None:
                continue
            ax_f.plot(v, rm["frequency_hz"], "D", ms=7, mfc="none", color=RUN,
                      label=None if done_run else "the run's own result (online)")
            ax_z.plot(v, 100 * rm["damping_ratio"], "D", ms=7, mfc="none", color=RUN)
            done_run = True
    # --- extrapolation
    vs = np.array([s.record.v_m_s for s in steps])
    v_lo = float(vs.min())
    v_hi = float(vs.max())
    vc = ex.v_crit_m_s if ex is not None else None
    if _finite(vc):
        v_hi = max(v_hi, float(vc) + 0.5)
    if pred is not None:
        v_hi = max(v_hi, float(pred.v_m_s[-1]))
        v_lo = min(v_lo, float(pred.v_m_s[0]))
    vv = np.linspace(min(vs.min(), v_lo), v_hi, 200)
    if ex is not None and ex.decay_rate is not None:
        dr = ex.decay_rate
        sig = np.polyval(dr.coefficients, vv)
        ax_s.plot(vv, sig, "--", color=EXTRAP, lw=1.5,
                  label=f"decay-rate trend -> V_crit {_fmtv(dr.v_crit_m_s)} m/s")
        # the same trend as a damping ratio, with the backward frequency's own linear trend
        fb = [(s.record.v_m_s, s.selected["backward"].frequency_hz) for s in res.extrapolation_steps]
        if len(fb) >= 2:
            cf = np.polyfit([a for a, _ in fb], [b for _, b in fb], 1)
            wb = 2 * math.pi * np.polyval(cf, vv)
            zeta = -sig / np.sqrt(sig**2 + wb**2)
            ax_z.plot(vv, 100 * zeta, "--", color=EXTRAP, lw=1.5, label="backward: decay-rate trend")
    if ex is not None and ex.flutter_margin is not None:
        zw = ex.flutter_margin
        rho = float(np.mean([s.record.air_density_kg_m3 or 1.225 for s in res.extrapolation_steps]))
        x_v = np.sqrt(2 * np.asarray(zw.x) / rho)
        ax_F.errorbar(x_v, zw.y, yerr=zw.y_std, fmt="s", ms=5, color="k", capsize=3, label="from the identified poles")
        ax_F.plot(vv, np.polyval(zw.coefficients, 0.5 * rho * vv**2), "--", color=EXTRAP, lw=1.5,
                  label=f"fit in q = rho V^2 / 2 -> V_crit {_fmtv(zw.v_crit_m_s)} m/s")
        ax_F.axhline(0, color="k", lw=0.8)
        if pred is not None and len(pred.modes) == 2:
            from ..analysis.extrapolate import flutter_margin

            b, f = pred.mode("backward"), pred.mode("forward")
            Fp = [flutter_margin(complex(lb), complex(lf)) for lb, lf in zip(b.eigenvalue, f.eigenvalue)]
            ax_F.plot(b.v_m_s, Fp, ":", color="0.3", lw=1.5, label="from the predicted poles")
            ax_F.legend(fontsize=8, loc="best")
    else:
        ax_F.text(0.5, 0.5, "flutter margin: needs both whirl modes at two speeds or more",
                  transform=ax_F.transAxes, ha="center", va="center", color="0.4")
    for ax in axes:
        ax.grid(alpha=0.3)
        if _finite(vc):
            lo, hi = ex.interval_m_s
            ax.axvline(vc, color=EXTRAP, lw=1.5)
            if _finite(lo):
                ax.axvspan(lo, hi if _finite(hi) else vv[-1], color=EXTRAP, alpha=0.12, lw=0)
        if pred is not None and _finite(pred.v_crit_m_s):
            ax.axvline(pred.v_crit_m_s, color=COLORS["backward"], ls=":", lw=1.5)
    ax_z.axhline(0, color="k", lw=0.8)
    ax_s.axhline(0, color="k", lw=0.8)
    # labels and legends
    ax_f.set_ylabel("frequency [Hz]")
    ax_z.set_ylabel("damping ratio zeta [%]")
    ax_s.set_ylabel("decay rate sigma = Re(lambda) [1/s]\n(above 0: unstable)")
    ax_F.set_ylabel("flutter margin F [rad^4/s^4]")
    ax_F.set_xlabel("tunnel speed V [m/s] (measured mean over each window)")
    marks = []
    if _finite(vc):
        lo, hi = ex.interval_m_s
        marks.append(f"extrapolated V_crit = {vc:.2f} m/s [{_fmtv(lo)}, {_fmtv(hi)}] ({100 * ex.confidence:.0f} %)")
    if pred is not None and _finite(pred.v_crit_m_s):
        marks.append(f"predicted V_crit = {pred.v_crit_m_s:.2f} m/s (dotted)")
    ax_f.set_title("whirl modes against tunnel speed\n" + "; ".join(marks), fontsize=10)
    ax_f.legend(fontsize=8, loc="best")
    for ax in (ax_z, ax_s, ax_F):
        h, _ = ax.get_legend_handles_labels()
        if h:
            ax.legend(fontsize=8, loc="best")
    ax_F.set_xlim(vv[0] - 0.2, vv[-1] + 0.2)
    # keep the damping panel on the data (the extrapolated line may run far)
    zs = [100 * m.damping_ratio for s in steps for m in s.modes]
    if pred is not None:
        zs += [float(np.nanmin(100 * m.damping_ratio)) for m in pred.modes] + \
              [float(np.nanmax(100 * m.damping_ratio)) for m in pred.modes]
    if zs:
        lo, hi = min(min(zs), 0.0), max(zs)
        ax_z.set_ylim(lo - 0.1 * (hi - lo) - 0.2, hi + 0.1 * (hi - lo) + 0.2)
    return _save(fig, path)


def _fmtv(x, spec=".2f") -> str:
    return format(float(x), spec) if _finite(x) else ("inf" if x is not None and x == math.inf else "-")


# ============================================================================ spectrogram

def _decimated(t, x, target_hz: float):
    from scipy.signal import decimate

    fs = (t.size - 1) / (t[-1] - t[0]) if t.size > 1 else 1.0
    q = max(int(fs // target_hz), 1)
    if q == 1:
        return t, x, fs
    y = decimate(x - np.mean(x), q, ftype="fir", zero_phase=True)
    return t[::q][: y.size], y, fs / q


def plot_spectrogram(res, path, f_max_hz: float | None = None) -> Path:
    """Spectrograms of the pitch and yaw accelerations over the whole run (whirl band)."""
    from scipy.signal import spectrogram

    d = res.data
    t0 = d.t_origin_s
    band_hi = res.band_hz[1] if res.band_hz else 10.0
    f_max = f_max_hz or min(max(1.3 * band_hi, 6.0), 20.0)
    fig, axes = figure(2, 1, figsize=(10, 7), sharex=True)
    im = None
    for ax, x, name in ((axes[0], d.pitch, "pitch"), (axes[1], d.yaw, "yaw")):
        t, y, fs = _decimated(d.accel_t_s, x, 4 * f_max)
        nper = int(min(max(64, round(8.0 * fs)), max(64, y.size // 4)))
        f, tt, S = spectrogram(y, fs=fs, nperseg=nper, noverlap=int(0.75 * nper), scaling="density", mode="psd")
        keep = f <= f_max
        SdB = 10 * np.log10(np.maximum(S[keep], 1e-30))
        vmax = float(np.percentile(SdB, 99.8))
        im = ax.pcolormesh(tt + t[0] - t0, f[keep], SdB, shading="auto", cmap="magma", vmin=vmax - 60, vmax=vmax)
        ax.set_ylabel(f"{name} frequency [Hz]")
        for s in res.steps:
            r = s.record
            ax.axvline(r.t0_s - t0, color="w", lw=0.8, ls="--")
            ax.axvline(r.t1_s - t0, color="w", lw=0.8, ls=":")
        for s in res.steps:
            for m in s.modes:
                ax.plot([s.record.t0_s - t0, s.record.t1_s - t0], [m.frequency_hz] * 2,
                        color=COLORS.get(m.whirl, "c"), lw=1.2, alpha=0.9)
        ax.set_ylim(0, f_max)
        ax.set_xlim(0, float(d.accel_t_s[-1] - t0))
    for s in res.steps:
        r = s.record
        axes[0].annotate(f"{r.v_m_s:.1f} m/s", ((r.t0_s + r.t1_s) / 2 - t0, f_max), xycoords="data",
                         ha="center", va="bottom", fontsize=7, annotation_clip=False)
    axes[1].set_xlabel("time since the start of the recording [s]")
    cb = fig.colorbar(im, ax=list(axes), shrink=0.9, pad=0.02)
    cb.set_label("PSD [dB re 1 (rad/s^2)^2/Hz]")
    axes[0].set_title("pylon angular accelerations: spectrogram (windows between white lines, "
                      "identified modes as coloured bars)", fontsize=10, pad=14)
    return _save(fig, path)


# ============================================================================ whirl orbits

def orbit_sense(yaw: np.ndarray, pitch: np.ndarray) -> str:
    """``"clockwise"`` or ``"counter-clockwise"``: sense of the tip path ``(psi, theta)`` seen from the front.

    Screen coordinates (right, up) = (yaw, pitch) (the convention of
    :mod:`whirlrig.base.whirl`); the sign of the enclosed (shoelace) area gives the
    sense: positive is counter-clockwise.
    """
    x, y = np.asarray(yaw, float), np.asarray(pitch, float)
    area = 0.5 * float(np.sum(x[:-1] * y[1:] - x[1:] * y[:-1]))
    return "counter-clockwise" if area > 0 else "clockwise"


def _band_angle(t, acc, f_hz: float, rel_halfwidth: float = 0.15):
    """Angle [rad] of one mode from an angular acceleration: zero-phase band-pass around ``f_hz``,
    then theta = -theta'' / w^2 (exact for a narrow-band signal)."""
    from scipy.signal import butter, sosfiltfilt

    fs = (t.size - 1) / (t[-1] - t[0])
    lo, hi = f_hz * (1 - rel_halfwidth), f_hz * (1 + rel_halfwidth)
    sos = butter(3, [lo, min(hi, 0.45 * fs)], btype="bandpass", fs=fs, output="sos")
    y = sosfiltfilt(sos, acc - np.mean(acc))
    return -y / (2 * math.pi * f_hz) ** 2


def _orbit_steps(res, n: int) -> list:
    cands = [s for s in res.steps if not s.record.held and any(m is not None for m in s.selected.values())]
    if len(cands) <= n:
        return cands
    idx = np.unique(np.round(np.linspace(0, len(cands) - 1, n)).astype(int))
    return [cands[i] for i in idx]


def plot_orbits(res, path, n_steps: int = 4, cycles: float = 3.0) -> Path | None:
    """Pylon-tip orbits (pitch against yaw, seen from the front) of the backward and forward modes.

    For up to ``n_steps`` windows (spread over the run), each mode's band (+-15 % around its
    identified frequency) is taken from the accelerations, turned into angles, and ``cycles``
    cycles from the largest amplitude (just after the tap) are drawn, with arrows in the sense of
    motion. The title says the sense and what it means for the rig's rotation.
    """
    steps = _orbit_steps(res, n_steps)
    if not steps:
        return None
    rotation = "ccw_from_front" if res.rig is None else str(res.rig.operating.rotation)
    rows = ("backward", "forward")
    fig, axes = figure(2, len(steps), figsize=(3.6 * len(steps) + 0.6, 8.2), squeeze=False, constrained_layout=True)
    for j, s in enumerate(steps):
        r = s.record
        for i, tag in enumerate(rows):
            ax = axes[i, j]
            m = s.selected.get(tag)
            f = m.frequency_hz if m is not None else None
            if f is None:
                p = s.predicted_mode(tag)
                f = None if p is None else p.frequency_hz
            if f is None or r.t_s.size < 64:
                ax.text(0.5, 0.5, f"no {tag} mode", transform=ax.transAxes, ha="center", va="center", color="0.4")
                ax.set_xticks([])
                ax.set_yticks([])
                continue
            th = _band_angle(r.t_s, r.pitch, f)
            ps = _band_angle(r.t_s, r.yaw, f)
            fs = (r.t_s.size - 1) / (r.t_s[-1] - r.t_s[0])
            skip = int(min(2.0 / f, 0.2 * (r.t_s[-1] - r.t_s[0])) * fs)      # filter edge
            amp = np.hypot(th, ps)
            k0 = skip + int(np.argmax(amp[skip: max(skip + 1, amp.size - int(cycles / f * fs))]))
            k1 = min(k0 + int(round(cycles / f * fs)), th.size)
            x, y = 1e3 * ps[k0:k1], 1e3 * th[k0:k1]
            c = COLORS.get(tag, "k")
            ax.plot(x, y, color=c, lw=1.3)
            ax.plot(x[0], y[0], "o", color=c, ms=5)
            step = max((k1 - k0) // int(4 * cycles), 1)
            for k in range(step, x.size - 1, step):
                ax.annotate("", xy=(x[k + 1], y[k + 1]), xytext=(x[k], y[k]),
                            arrowprops=dict(arrowstyle="-|>", color=c, lw=1.2, mutation_scale=14))
            lim = 1.15 * max(np.max(np.abs(x)), np.max(np.abs(y)), 1e-9)
            ax.set_xlim(-lim, lim)
            ax.set_ylim(-lim, lim)
            ax.set_aspect("equal")
            ax.axhline(0, color="0.8", lw=0.6)
            ax.axvline(0, color="0.8", lw=0.6)
            ax.grid(alpha=0.3)
            sense = orbit_sense(x, y)
            backward_sense = "clockwise" if rotation == "ccw_from_front" else "counter-clockwise"
            means = "backward" if sense == backward_sense else "forward"
            tagtxt = m.whirl if m is not None else "predicted f"
            ax.set_title(f"{r.v_m_s:.1f} m/s, {r.rpm:.0f} rpm: {tag} band {f:.2f} Hz\n"
                         f"{sense} = {means} whirl (tag: {tagtxt})", fontsize=9)
            if i == len(rows) - 1:
                ax.set_xlabel("yaw psi [mrad] (tip right)")
            if j == 0:
                ax.set_ylabel("pitch theta [mrad] (tip up)")
    fig.suptitle(f"pylon-tip orbits seen from the front ({cycles:g} cycles from the largest amplitude; "
                 f"dot: start; propeller {rotation.replace('_', ' ')})", fontsize=10)
    return _save(fig, path)


# ============================================================================ run overview

#: Colours of the procedure's states in the run overview (any other state: grey).
STATE_COLORS = {"IDLE": "0.85", "PREFLIGHT": "#d5dbdb", "SPIN_UP": "#f5cba7", "SET_SPEED": "#aed6f1",
                "SETTLE": "#a9cce3", "EXCITE": "#f9e79f", "ACQUIRE": "#a9dfbf", "ASSESS": "#d2b4de",
                "PAUSED": "#fad7a0", "HOLD": "#fad7a0", "SPIN_DOWN": "#e6b0aa", "SAFE": "#58d68d", "DONE": "#7fb3d5",
                "UNSAFE_UNCONFIRMED": "#e74c3c", "CHECKLIST": "#e8daef", "GROUND_TEST": "#d6eaf8",
                "UPDATE_MODEL": "#f6ddcc", "HOLD_POINT": "#f8c471"}
TRIP_COLOR = "#c0392b"


@dataclass(frozen=True)
class RunTimeline:
    """What the procedure did, from a recording: state bands, the trip and the SAFE moment [s, run clock].

    Attributes
    ----------
    bands : list of (t0_s, t1_s, state)
    trip_s : float or None
        First interlock trip.
    trip_text : str
        Its event message ("interlock 'damping' tripped: ...").
    safe_s : float or None
        Entry into SAFE.
    """

    bands: list
    trip_s: float | None
    trip_text: str
    safe_s: float | None


def run_timeline(reader, t_end_s: float) -> RunTimeline:
    """The procedure's timeline from ``/procedure/state`` and ``/procedure/events`` (empty without them)."""
    import json

    from ..base.bus import PROCEDURE_TOPICS

    entries = []
    for _, t_ns, data in reader.raw_messages([PROCEDURE_TOPICS["state"]]):
        try:
            entries.append((t_ns / 1e9, str(json.loads(data).get("state"))))
        except (ValueError, UnicodeDecodeError, AttributeError):
            continue
    bands = [(t0, entries[i + 1][0] if i + 1 < len(entries) else max(t_end_s, t0), st)
             for i, (t0, st) in enumerate(entries)]
    trip = next((e for e in reader.events() if e.get("kind") == "interlock" and (e.get("data") or {}).get("tripped")),
                None)
    safe = next((t0 for t0, _, st in bands if st == "SAFE"), None)
    return RunTimeline(bands, None if trip is None else trip["t_ns"] / 1e9, "" if trip is None else str(trip["message"]),
                       safe)


def _mark_timeline(axes, tl: RunTimeline, t0: float) -> None:
    ax_s = axes[0]
    seen = {}
    for a, b, st in tl.bands:
        color = STATE_COLORS.get(st, "0.7")
        ax_s.axvspan(a - t0, b - t0, color=color, lw=0)
        seen.setdefault(st, color)
        if b - a > 0.04 * max(tl.bands[-1][1] - tl.bands[0][0], 1e-9):
            ax_s.text((a + b) / 2 - t0, 0.5, st.replace("_", " ").lower(), ha="center", va="center", fontsize=6,
                      rotation=90 if b - a < 0.08 * (tl.bands[-1][1] - tl.bands[0][0]) else 0, clip_on=True)
    ax_s.set_yticks([])
    ax_s.set_ylabel("state", rotation=0, ha="right", va="center")
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles = [Patch(color=c, label=st) for st, c in seen.items()]
    for t, color, ls, label in ((tl.trip_s, TRIP_COLOR, "--", "trip"), (tl.safe_s, "#1e8449", "-", "SAFE")):
        if t is None:
            continue
        for ax in axes:
            ax.axvline(t - t0, color=color, ls=ls, lw=1.4)
        handles.append(Line2D([], [], color=color, ls=ls, label=f"{label} at {t - t0:.1f} s"))
    ax_s.legend(handles=handles, fontsize=6, ncol=min(len(handles), 7), loc="lower center",
                bbox_to_anchor=(0.5, 1.02), frameon=False)


def plot_run_overview(res, path) -> Path:
    """The procedure's states as bands, the trip and SAFE moments, rotor speed, tunnel speed and the
    whirl-band pylon accelerations against time, the acquisition windows shaded and numbered."""
    from scipy.signal import butter, sosfiltfilt

    d = res.data
    t0 = d.t_origin_s
    t_end = float(d.accel_t_s[-1]) if d.accel_t_s.size else t0
    tl = run_timeline(d.reader, t_end)
    fig, axes = figure(4, 1, figsize=(10, 9), sharex=True, gridspec_kw={"height_ratios": [0.35, 1, 1, 1]})
    ax_s, ax_r, ax_v, ax_a = axes
    if d.tach_t_s.size:
        ax_r.plot(d.tach_t_s - t0, d.rpm, color="k", lw=1.0, label="measured (tachometer)")
    else:
        ax_r.text(0.5, 0.5, "no tachometer reading (rotor still)", transform=ax_r.transAxes, ha="center")
    ax_r.set_ylabel("rotor speed [rpm]")
    if d.tunnel_t_s.size:
        ax_v.plot(d.tunnel_t_s - t0, d.tunnel_v_m_s, color="k", lw=1.0, label="measured (pitot)")
        if np.any(np.isfinite(d.tunnel_setpoint_m_s)):
            ax_v.plot(d.tunnel_t_s - t0, d.tunnel_setpoint_m_s, color="tab:orange", lw=1.2, ls="--", label="set point")
        ax_v.legend(fontsize=8, loc="upper left")
    ax_v.set_ylabel("tunnel speed [m/s]")
    band = res.band_hz or (0.5, 10.0)
    t, p, fs = _decimated(d.accel_t_s, d.pitch, 50.0)
    _, y, _ = _decimated(d.accel_t_s, d.yaw, 50.0)
    hi = min(band[1], 0.45 * fs)
    if t.size > 30 and band[0] < hi:
        sos = butter(3, [band[0], hi], btype="bandpass", fs=fs, output="sos")
        p, y = sosfiltfilt(sos, p), sosfiltfilt(sos, y)
    ax_a.plot(t - t0, p, color=COLORS["backward"], lw=0.6, label="pitch")
    ax_a.plot(t - t0, y, color=COLORS["forward"], lw=0.6, alpha=0.8, label="yaw")
    ax_a.set_ylabel(f"pylon acceleration [rad/s^2]\n({band[0]:g}-{band[1]:g} Hz band)")
    ax_a.set_xlabel("time since the start of the recording [s]")
    ax_a.legend(fontsize=8, loc="upper left")
    for k, s in enumerate(res.steps):
        r = s.record
        for ax in axes[1:]:
            ax.axvspan(r.t0_s - t0, r.t1_s - t0, color=WINDOW_SHADES[k % 2], alpha=0.25, lw=0)
        ax_r.annotate(f"step {r.step_index + 1}" + (" (held)" if r.held else ""), ((r.t0_s + r.t1_s) / 2 - t0, 1.0),
                      xycoords=("data", "axes fraction"), ha="center", va="bottom", fontsize=7,
                      annotation_clip=False)
    if tl.bands:
        _mark_timeline(axes, tl, t0)
    else:
        ax_s.text(0.5, 0.5, "no procedure states in the recording", transform=ax_s.transAxes, ha="center",
                  va="center", fontsize=8)
        ax_s.set_yticks([])
    for ax in axes[1:]:
        ax.grid(alpha=0.3)
    state = "" if d.complete else " - UNFINISHED recording (recovered)"
    trip = f"\n{tl.trip_text}" if tl.trip_text else ""
    ax_s.set_title(f"run overview: procedure states, acquisition windows shaded{state}{trip}", fontsize=9, pad=28)
    return _save(fig, path)


# ============================================================================ report documents

def _md_table(header: Sequence[str], rows: Iterable[Sequence]) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    for r in rows:
        out.append("| " + " | ".join(str(x) for x in r) + " |")
    return "\n".join(out)


def render_markdown(blocks: Sequence[tuple]) -> str:
    """Blocks ``("h1"|"h2"|"p"|"ul"|"table"|"img", ...)`` as Markdown."""
    out = []
    for b in blocks:
        kind = b[0]
        if kind in ("h1", "h2", "h3"):
            out.append("#" * int(kind[1]) + " " + b[1])
        elif kind == "p":
            out.append(b[1])
        elif kind == "ul":
            out.append("\n".join(f"- {x}" for x in b[1]))
        elif kind == "table":
            out.append(_md_table(b[1], b[2]))
        elif kind == "img":
            out.append(f"![{b[2]}]({b[1]})\n\n*{b[2]}*")
    return "\n\n".join(out) + "\n"


def render_html(blocks: Sequence[tuple], title: str) -> str:
    """The same blocks as one self-contained HTML page (the PNGs referenced next to it)."""
    e = _html.escape

    def inline(s: str) -> str:
        # the only Markdown the blocks use: **bold** and `code`
        s = e(s)
        parts = s.split("**")
        s = "".join(f"<b>{p}</b>" if i % 2 else p for i, p in enumerate(parts))
        parts = s.split("`")
        return "".join(f"<code>{p}</code>" if i % 2 else p for i, p in enumerate(parts))

    out = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{e(title)}</title><style>"
           "body{font-family:sans-serif;max-width:1100px;margin:2em auto;line-height:1.4}"
           "table{border-collapse:collapse;font-size:0.9em}td,th{border:1px solid #bbb;padding:2px 6px;"
           "text-align:right}th{background:#eee}img{max-width:100%}figcaption{font-style:italic}"
           "</style></head><body>"]
    for b in blocks:
        kind = b[0]
        if kind in ("h1", "h2", "h3"):
            out.append(f"<{kind}>{inline(b[1])}</{kind}>")
        elif kind == "p":
            out.append(f"<p>{inline(b[1])}</p>")
        elif kind == "ul":
            out.append("<ul>" + "".join(f"<li>{inline(x)}</li>" for x in b[1]) + "</ul>")
        elif kind == "table":
            out.append("<table><tr>" + "".join(f"<th>{inline(h)}</th>" for h in b[1]) + "</tr>"
                       + "".join("<tr>" + "".join(f"<td>{inline(str(x))}</td>" for x in r) + "</tr>" for r in b[2])
                       + "</table>")
        elif kind == "img":
            out.append(f"<figure><img src='{e(b[1])}' alt='{e(b[2])}'><figcaption>{e(b[2])}</figcaption></figure>")
    out.append("</body></html>")
    return "\n".join(out)


def _f(x, spec=".3f") -> str:
    return format(float(x), spec) if _finite(x) else "-"


def _pct(x, spec=".2f") -> str:
    return format(100 * float(x), spec) if _finite(x) else "-"


def _pm(x, s, spec=".3f", scale=1.0) -> str:
    """``x +- s`` with the std to two significant digits."""
    if not _finite(x):
        return "-"
    v = format(scale * float(x), spec)
    return v + (f" +- {scale * float(s):.2g}" if _finite(s) else "")


_METHOD_NAMES = {"combined": "combined", "decay_rate": "decay-rate", "zimmerman_weissenburger": "Zimmerman-Weissenburger",
                 "none": "no crossing"}


#: The events of a run the operator's log of the report lists (issues 11, 13): notes, the checklist, the hold
#: points' answers, the model update.
_OPERATOR_LOG_KINDS = ("note", "model")


def operator_log_blocks(events) -> list[tuple]:
    """The report's "Operator log": each operator note, checklist acknowledgement, hold-point answer and the
    ground test's model update (prior and updated prediction, the reason), timestamped on the run clock."""
    rows = []
    for e in events:
        kind, data = e.get("kind"), e.get("data") or {}
        hold_answer = kind == "operator" and data.get("word") in ("go", "stop") and data.get("accepted")
        if kind in _OPERATOR_LOG_KINDS or data.get("checklist_item") or hold_answer:
            step = e.get("step")
            rows.append([f"{e.get('t_ns', 0) / 1e9:.1f}", "-" if step is None or step < 0 else str(step + 1),
                         kind, " ".join(str(e.get("message", "")).split())])
    if not rows:
        return []
    return [("h2", "Operator log"), ("table", ["t [s]", "step", "kind", "entry"], rows)]


def analysis_blocks(res, figures: dict) -> list[tuple]:
    """The report of one analysed recording as renderable blocks."""
    d = res.data
    rep = d.reader.report
    blocks: list[tuple] = [("h1", f"Whirl-flutter run analysis: {Path(res.path).name}")]
    facts = [f"recording: `{res.path}` ({'complete' if rep.complete else '**unfinished** - recovered '}"
             f"{'' if rep.complete else f'{rep.messages} messages, {rep.truncated_bytes} trailing bytes dropped'})",
             f"{len(res.steps)} acquisition windows, {d.accel_t_s.size} accelerometer samples over "
             f"{(d.accel_t_s[-1] - d.accel_t_s[0]) if d.accel_t_s.size else 0:.0f} s",
             f"identification: method `{res.method}`, band "
             f"{'-'.join(f'{x:g}' for x in res.band_hz) + ' Hz' if res.band_hz else 'default'}; "
             "modes re-identified from the raw pitch and yaw accelerations of each window"]
    if res.rig is not None:
        facts.append(f"rig: **{res.rig.name}** from {res.rig_source}; prediction: {res.model_name} model"
                     + {"updated": ", **updated from the ground test**",
                        "prior": ", prior (not updated from measurements)"}.get(res.prediction_source, ""))
    if res.outcome:
        o = res.outcome
        facts.append(f"run outcome: {o.get('outcome', '?')} ({o.get('reason', '')}), final state "
                     f"{o.get('final_state', '?')}" + (f", trip: {o['trip']}" if o.get("trip") else ""))
    blocks.append(("ul", facts))

    # --- flutter speed
    blocks.append(("h2", "Flutter speed"))
    ex = res.extrapolation
    rows = []
    if ex is not None:
        lo, hi = ex.interval_m_s
        rows.append([f"extrapolated (re-identified, {_METHOD_NAMES.get(ex.method, ex.method)})", _f(ex.v_crit_m_s, ".2f"),
                     f"[{_fmtv(lo)}, {_fmtv(hi)}] ({100 * ex.confidence:.0f} %)", ex.message])
        for t in (ex.decay_rate, ex.flutter_margin):
            if t is not None:
                rows.append([f"- {_METHOD_NAMES.get(t.method, t.method)} trend", _f(t.v_crit_m_s, ".2f"),
                             f"[{_fmtv(t.interval_m_s[0])}, {_fmtv(t.interval_m_s[1])}]", t.note or ""])
    run_vc, run_iv = res.run_v_crit
    if run_vc is not None:
        rows.append(["the run's own (online, last step)", _f(run_vc, ".2f"),
                     "-" if not run_iv else f"[{_fmtv(run_iv[0])}, {_fmtv(run_iv[1])}]", ""])
    if res.prediction is not None:
        pv = res.prediction.v_crit_m_s
        note = ["" if pv is not None else "no crossing in the predicted range",
                {"updated": "the model the ground test updated (rig.updated.yaml; the steps below compare with it)",
                 "prior": "the prior model (not updated from measurements)"}.get(res.prediction_source, "")]
        rows.append([f"predicted ({res.model_name}, {res.prediction_rpm:.0f} rpm)", _f(pv, ".2f"), "-",
                     "; ".join(n for n in note if n)])
    if d.updated_prediction is not None:       # the run's own: before and after its ground test
        for label, p in (("the run's prior prediction", d.prediction), ("the run's updated prediction", d.updated_prediction)):
            if p is not None:
                iv = p.v_crit_interval_m_s
                rows.append([f"{label} ({p.model}, {p.rpm:.0f} rpm)", _f(p.v_crit_m_s, ".2f"),
                             "-" if not iv else f"[{_fmtv(iv[0])}, {_fmtv(iv[1])}] (90 %)", ""])
    if rows:
        blocks.append(("table", ["estimate", "V_crit [m/s]", "interval [m/s]", "note"], rows))
    else:
        blocks.append(("p", "No flutter-speed estimate (see the notes)."))

    # --- steps
    blocks.append(("h2", "Steps"))
    rows = []
    for s in res.steps:
        r = s.record
        run_modes = {m.get("name"): m for m in (s.run or {}).get("modes", [])}
        label = f"{r.step_index + 1}" + (" (held)" if r.held else "") + (f" ({r.source})" if r.source != "window" else "")
        if not s.modes:
            rows.append([label, _f(r.v_m_s, ".2f"), _f(r.rpm, ".0f"), s.error or "no mode identified",
                         "", "", "", "", "", ""])
            continue
        for m in s.modes:
            chosen = next((k for k, sm in s.selected.items() if sm is m), None)
            p = s.predicted_mode(chosen) if chosen else None
            dz = None
            if p is not None and _finite(m.damping_ratio_std) and m.damping_ratio_std > 0:
                dz = (m.damping_ratio - p.damping_ratio) / m.damping_ratio_std
            rm = run_modes.get(chosen) if chosen else None
            name = m.whirl + ("" if chosen else " (other)")
            rows.append([label, _f(r.v_m_s, ".2f"), _f(r.rpm, ".0f"), name,
                         _pm(m.frequency_hz, m.frequency_std_hz), _pm(m.damping_ratio, m.damping_ratio_std, ".3f", 100),
                         _f(None if p is None else p.frequency_hz), _pct(None if p is None else p.damping_ratio, ".3f"),
                         _f(dz, "+.1f"),
                         "-" if rm is None else f"{_f(rm.get('frequency_hz'))} / {_pct(rm.get('damping_ratio'), '.3f')}"])
            label = ""
    blocks.append(("table", ["step", "V [m/s]", "rpm", "mode", "f [Hz]", "zeta [%]", "predicted f [Hz]",
                             "predicted zeta [%]", "(zeta - pred) / std", "run's own f [Hz] / zeta [%]"], rows))
    blocks.append(("p", "Uncertainties are one standard deviation of the identification. 'other' rows are "
                        "further poles the identification stands behind that were not taken as the step's "
                        "backward or forward estimate (on a free decay the strongest pole of each whirl "
                        "direction near the predicted frequency; on ambient data the nearest)."))
    # --- figures
    captions = {
        "modes_vs_speed": "Frequency, damping ratio and decay rate of the whirl modes against the tunnel speed: "
                          "identified (error bars +-1 std), predicted (lines), the run's own results (diamonds), "
                          "extrapolations (green dashed) with the extrapolated V_crit and its interval (green).",
        "spectrogram": "Spectrogram of the pitch and yaw accelerations; identified modes as coloured bars over "
                       "their windows.",
        "whirl_orbits": "Pylon-tip orbits seen from the front, per mode band, a few cycles after the tap.",
        "run_overview": "The procedure's states (bands), the interlock trip (red dashed) and the SAFE moment (green), "
                        "rotor speed, tunnel speed and whirl-band pylon accelerations; acquisition windows shaded "
                        "and numbered.",
    }
    blocks.append(("h2", "Figures"))
    for key in ("modes_vs_speed", "spectrogram", "whirl_orbits", "run_overview"):
        if figures.get(key) is not None:
            blocks.append(("img", Path(figures[key]).name, captions[key]))
    blocks += operator_log_blocks(d.reader.events())
    if res.notes or rep.problems:
        blocks.append(("h2", "Notes"))
        blocks.append(("ul", list(res.notes) + [f"reader: {p}" for p in rep.problems]))
    return blocks


def write_analysis_report(res, outdir, html: bool = False) -> list[Path]:
    """Write the figures and ``report.md`` (and ``report.html``) of a ``whirl analyze`` result to ``outdir``."""
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    figs = {
        "modes_vs_speed": plot_modes_vs_speed(res, out / "modes_vs_speed.png"),
        "spectrogram": plot_spectrogram(res, out / "spectrogram.png"),
        "whirl_orbits": plot_orbits(res, out / "whirl_orbits.png"),
        "run_overview": plot_run_overview(res, out / "run_overview.png"),
    }
    if figs["modes_vs_speed"] is None:
        res.notes.append("no modes-against-speed figure: fewer than two tunnel speeds (a ground test? "
                         "see 'whirl calibrate')")
    blocks = analysis_blocks(res, figs)
    files = [p for p in figs.values() if p is not None]
    md = out / "report.md"
    md.write_text(render_markdown(blocks), encoding="utf-8")
    files.append(md)
    if html:
        h = out / "report.html"
        h.write_text(render_html(blocks, f"whirl analyze: {Path(res.path).name}"), encoding="utf-8")
        files.append(h)
    return files


# ============================================================================ calibration

def plot_calibration(cal, path) -> Path:
    """Ground-test frequencies and damping ratios against rotor speed: measured (+-1 std), model with
    the nominal pylon (dashed) and with the fitted one (solid)."""
    fig, axes = figure(2, 1, figsize=(7.5, 8), sharex=True)
    ax_f, ax_z = axes
    for name, curves, ls in (("nominal", cal.curves_before, "--"), ("calibrated", cal.curves_after, "-")):
        rpm = np.asarray(curves["rpm"])
        for k in range(np.asarray(curves["frequency_hz"]).shape[1]):
            f = np.asarray(curves["frequency_hz"])[:, k]
            z = np.asarray(curves["damping_ratio"])[:, k]
            c = COLORS["backward"] if k == 0 else COLORS["forward"]
            lab = f"model, {name} pylon" if k == 0 else None
            ax_f.plot(rpm, f, ls, color=c, lw=1.4, alpha=0.9 if ls == "-" else 0.6, label=lab)
            ax_z.plot(rpm, 100 * z, ls, color=c, lw=1.4, alpha=0.9 if ls == "-" else 0.6)
    done = set()
    for pt in cal.points:
        for m in pt.modes:
            tag = getattr(m, "whirl", "unknown")
            c = COLORS.get(tag, "k")
            lab = None if tag in done else f"measured {tag if tag != 'unknown' else '(rotor still)'} (+-1 std)"
            done.add(tag)
            ax_f.errorbar(pt.rpm, m.frequency_hz, yerr=_std(m.frequency_std_hz), fmt="o", color=c, ms=5,
                          capsize=3, label=lab)
            ax_z.errorbar(pt.rpm, 100 * m.damping_ratio, yerr=100 * _std(m.damping_ratio_std), fmt="o", color=c,
                          ms=5, capsize=3)
    ax_f.set_ylabel("frequency [Hz]")
    ax_z.set_ylabel("damping ratio zeta [%]")
    ax_z.set_xlabel("rotor speed [rpm] (tunnel off)")
    for ax in axes:
        ax.grid(alpha=0.3)
    ax_f.legend(fontsize=8, loc="best")
    p, n = cal.fitted, cal.nominal

    def fig_of(key, sym, unit):
        return f"{sym} = {p[key]:.4g} {unit} (x{p[key] / n[key]:.3f})" if n[key] else f"{sym} = {p[key]:.4g} {unit}"

    if "stiffness_pitch_Nm_rad" not in p:     # the beam's parameters (predictions/updating.py)
        fitted = [fig_of(k, k, "") for k in p]
    elif cal.symmetric:
        fitted = [fig_of("stiffness_pitch_Nm_rad", "K", "N.m/rad"), fig_of("damping_pitch_N_m_s_rad", "C", "N.m.s/rad")]
    else:
        fitted = [fig_of("stiffness_pitch_Nm_rad", "K_theta", "N.m/rad"), fig_of("stiffness_yaw_Nm_rad", "K_psi", "N.m/rad"),
                  fig_of("damping_pitch_N_m_s_rad", "C_theta", "N.m.s/rad"), fig_of("damping_yaw_N_m_s_rad", "C_psi", "N.m.s/rad")]
    ax_f.set_title("ground test: pylon modes against rotor speed (tunnel off)\nfitted pylon: " + ", ".join(fitted)
                   + " vs nominal", fontsize=9)
    return _save(fig, path)


def calibration_blocks(cal, figure_path: Path | None) -> list[tuple]:
    blocks: list[tuple] = [("h1", f"Pylon calibration from {Path(cal.recording).name}")]
    blocks.append(("ul", [f"recording: `{cal.recording}`", f"rig: `{cal.rig_source}` ({cal.model_name} model)",
                          f"calibrated rig written to `{cal.output}`",
                          f"{len(cal.points)} ground-test points (rotor speeds "
                          f"{', '.join(f'{p.rpm:.0f}' for p in cal.points)} rpm)",
                          f"fit: {cal.result.message} ({cal.result.nfev} evaluations), reduced chi^2 = "
                          f"{_f(cal.result.reduced_chi2, '.2f')}"]))
    blocks.append(("h2", "Fitted pylon"))
    rows = [[k, f"{cal.nominal[k]:.5g}", f"{v:.5g} +- {cal.fitted_std.get(k, float('nan')):.2g}",
             f"{v / cal.nominal[k]:.4f}" if cal.nominal[k] else "-"] for k, v in cal.fitted.items()]
    blocks.append(("table", ["rig key", "nominal", "fitted", "fitted / nominal"], rows))
    blocks.append(("h2", "Flutter speed"))
    blocks.append(("table", ["pylon", "V_crit [m/s]", "critical mode"],
                   [["nominal", _f(cal.v_crit_before, ".2f"), cal.mode_before or "-"],
                    ["calibrated", _f(cal.v_crit_after, ".2f"), cal.mode_after or "-"]]))
    blocks.append(("p", f"predicted at {cal.v_crit_rpm:.0f} rpm with the {cal.model_name} model"))
    blocks.append(("h2", "Measured against model"))
    rows = []
    for pt, before, after in zip(cal.points, cal.result_before, cal.result.predicted):
        for m in pt.modes:
            b = _nearest(m, before)
            a = _nearest(m, after)
            rows.append([f"{pt.rpm:.0f}", m.whirl, _pm(m.frequency_hz, m.frequency_std_hz),
                         _pm(m.damping_ratio, m.damping_ratio_std, ".3f", 100),
                         f"{_f(None if b is None else b.frequency_hz)} / {_pct(None if b is None else b.damping_ratio, '.3f')}",
                         f"{_f(None if a is None else a.frequency_hz)} / {_pct(None if a is None else a.damping_ratio, '.3f')}"])
    blocks.append(("table", ["rpm", "mode", "measured f [Hz]", "measured zeta [%]", "nominal model f / zeta",
                             "calibrated model f / zeta"], rows))
    if figure_path is not None:
        blocks.append(("img", Path(figure_path).name, "Ground-test modes against rotor speed: measured, model "
                                                       "before (dashed) and after (solid) the fit."))
    if cal.notes:
        blocks.append(("h2", "Notes"))
        blocks.append(("ul", list(cal.notes)))
    return blocks


def _nearest(m, pred):
    same = [p for p in pred if getattr(p, "whirl", None) == m.whirl and m.whirl != "unknown"]
    pool = same or list(pred)
    return min(pool, key=lambda p: abs(p.frequency_hz - m.frequency_hz)) if pool else None


def write_calibration_report(cal, outdir, html: bool = False) -> list[Path]:
    """``calibration.png`` and ``calibration.md`` (and ``.html``) of a ``whirl calibrate`` result."""
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    fig = plot_calibration(cal, out / "calibration.png")
    blocks = calibration_blocks(cal, fig)
    md = out / "calibration.md"
    md.write_text(render_markdown(blocks), encoding="utf-8")
    files = [fig, md]
    if html:
        h = out / "calibration.html"
        h.write_text(render_html(blocks, f"whirl calibrate: {Path(cal.recording).name}"), encoding="utf-8")
        files.append(h)
    return files
