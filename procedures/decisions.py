"""Go/no-go under uncertainty: what a step's assessment lets the procedure do next (issues 10, 11, 13).

Pure functions on the plan, the step's :class:`~whirlrig.procedures.commands.Assessment` and the
prediction; the machine (:mod:`whirlrig.procedures.machine`) calls them at ASSESS and before each
new speed. The rules, as flight-flutter practice applies them:

* **Each whirl mode's damping against the limit, with its std** (:func:`mode_verdicts`, the verdicts
  of :func:`~whirlrig.procedures.interlocks.damping_verdict`): *clear* when the estimate stands
  ``1 / undecided_std_fraction`` std clear of ``limits.min_damping_ratio`` (two std by default),
  *undecided* when it does not, *violated* / *growing* when the limit is crossed (or the mode grows)
  at the plan's one-sided ``limits.damping_confidence`` (the damping interlock trips on those).
* **Undecided: extend the dwell** at the same speed (one more dwell, one more tap set, and the whole
  extended record identified), at most ``acquisition.max_holds`` times. Still undecided with the
  estimate *below* the limit: the damping criterion stops the rig (SAFE; it never steps up past a
  damping it measured below the limit). Still undecided above it: the procedure steps on
  (``acquisition.on_undecided: go``, the damping interlock armed for the next step) or ends the
  campaign there (``stop``).
* **A sustained oscillation where the backward mode is predicted, and no backward mode**
  (:meth:`~whirlrig.procedures.commands.Assessment.oscillation_at`): the window held a stationary
  backward-whirling line there. That is a limit cycle (flutter held by a nonlinearity), or a lightly
  damped mode whose amplitude correlation time ``1 / (zeta omega)`` is not short against the window
  (the scale ``1 / (2 pi f T)``: 0.24 % at 2.2 Hz in 30 s). It is a scale, not a bound: in white-forced
  ambient records (30 s, 2.2 Hz) only 3 of 20 modes at 0.05 % and none of 20 at 0.1-0.6 % were taken
  for a line, while on the twin, under a tap and 3.6-3.9 times Table 5.1's turbulence, modes at 0.18 %
  and 0.375 % were. A longer window tells the two apart (a mode's phase diffuses), so the dwell is
  extended, never refreshed; still sustained after ``max_holds`` extensions, the damping criterion
  stops the rig (SAFE): it cannot be cleared, and it may be flutter.
* **The margin that governs is the smaller one** (:func:`governing_margin`): the margins to the
  predicted and to the extrapolated V_crit, the lower V_crit deciding.
* **The step shrinks as that margin falls** (``tunnel.step_rule``,
  :meth:`~whirlrig.procedures.plan.StepRule.next_speed`).
* **Taps are sized in force** (:func:`tap_impulse`): the impulse is lowered until the predicted
  band-passed response stays below a fraction of the acceleration limits at that test point.
* **A model mismatch is flagged** when a measured whirl mode's frequency or damping differs from the
  prediction significantly (3 std of the difference) and materially (0.5 % / 0.05 %)
  (:meth:`~whirlrig.procedures.commands.ModeEstimate.is_mismatch`, :mod:`whirlrig.analysis.mismatch`).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from .commands import MISMATCH_SIGMA, Assessment, PredictionSummary
from .interlocks import WHIRL_MODES, damping_verdict, one_sided_z

__all__ = ["Decision", "ModeVerdict", "mode_verdicts", "governing_margin", "step_decision", "tap_impulse",
           "band_for", "describe_modes", "hold_text", "oscillation_text"]


class Decision(str, enum.Enum):
    GO = "go"        # next step
    HOLD = "hold"    # excite and acquire again at this step (a fresh window, or the window extended)
    STOP = "stop"    # end the campaign normally (SPIN_DOWN)
    TRIP = "trip"    # the damping criterion stops the rig (SAFE): not cleared, and below the limit


@dataclass(frozen=True)
class ModeVerdict:
    """One whirl mode of a step against the damping limit (ratios, not %)."""

    name: str
    damping_ratio: float
    damping_ratio_std: float | None
    distance: float                    # damping - limit (negative: below the limit)
    verdict: str                       # clear | undecided | violated | growing
    mismatch: bool

    def to_json(self) -> dict:
        return {"name": self.name, "damping_ratio": self.damping_ratio, "damping_ratio_std": self.damping_ratio_std,
                "distance_to_limit": self.distance, "verdict": self.verdict, "mismatch": self.mismatch}


def mode_verdicts(a: Assessment, plan) -> list[ModeVerdict]:
    """The verdict of each identified whirl mode of ``a`` (backward first)."""
    lim = plan.limits
    z = one_sided_z(getattr(lim, "damping_confidence", 0.95))
    out = []
    for name in WHIRL_MODES:
        m = a.mode(name)
        if m is None or not math.isfinite(m.damping_ratio):
            continue
        v = damping_verdict(m.damping_ratio, m.damping_ratio_std, lim.min_damping_ratio, z,
                            plan.undecided_std_fraction)
        if v == "clear" and m.damping_ratio_std is not None and m.damping_ratio_std > plan.max_damping_std:
            v = "undecided"                                      # an estimate too loose to clear anything
        out.append(ModeVerdict(name, m.damping_ratio, m.damping_ratio_std, m.damping_ratio - lim.min_damping_ratio,
                               v, m.is_mismatch(MISMATCH_SIGMA)))
    return out


def governing_margin(v_m_s: float | None, prediction: PredictionSummary | None,
                     v_crit_extrapolated_m_s: float | None) -> tuple[float, str, float] | None:
    """``(margin [m/s], "predicted" | "extrapolated", V_crit)``: the smaller margin, None without any."""
    if v_m_s is None or not math.isfinite(v_m_s):
        return None
    cands = []
    vcp = None if prediction is None else prediction.v_crit_m_s
    for vc, source in ((vcp, "predicted"), (v_crit_extrapolated_m_s, "extrapolated")):
        if vc is not None and math.isfinite(vc):
            cands.append((vc - v_m_s, source, vc))
    return min(cands) if cands else None


def _pct(x: float) -> str:
    return f"{100 * x:.2f}"


def oscillation_text(osc: dict, window_s: float) -> str:
    """``sustained backward-whirl oscillation at 2.195 Hz (20x the background) over 30 s, where ...``."""
    f = float(osc["frequency_hz"])
    bound = 1.0 / (2.0 * math.pi * f * window_s) if window_s > 0 else math.inf
    at = "" if osc.get("predicted_frequency_hz") is None else f" ({float(osc['predicted_frequency_hz']):.3f} Hz)"
    return (f"sustained {osc.get('whirl', 'backward')}-whirl oscillation at {f:.3f} Hz "
            f"({float(osc.get('power_over_background', math.nan)):.0f}x the background) over {window_s:.0f} s where the "
            f"{osc.get('near_mode', 'backward')} mode is predicted{at} and no mode identified: a limit cycle, or a lightly "
            f"damped mode this window cannot tell from one (1 / (2 pi f T) = {100 * bound:.2f} %)")


def describe_modes(verdicts: list[ModeVerdict]) -> str:
    """``backward 0.39±0.08 % (+0.19 % from the limit, clear)``, one per mode."""
    parts = []
    for v in verdicts:
        pm = "" if v.damping_ratio_std is None else f"±{_pct(v.damping_ratio_std)}"
        parts.append(f"{v.name} {_pct(v.damping_ratio)}{pm} % ({100 * v.distance:+.2f} % from the limit, {v.verdict}"
                     + (", MODEL MISMATCH" if v.mismatch else "") + ")")
    return "; ".join(parts)


def step_decision(plan, a: Assessment, prediction: PredictionSummary | None, next_v_m_s: float | None,
                  holds: int) -> tuple[Decision, str, dict]:
    """Go / hold / stop after a tunnel step (module docstring); ``(decision, reason, data)``.

    ``data["window"]`` is ``"fresh"`` for a hold after a failed identification and ``"extended"`` for
    a hold that extends the dwell of an undecided step.
    """
    bw = a.mode("backward")
    data: dict = {"window": None, "next_v_m_s": next_v_m_s}
    osc = None if a.error or bw is not None else a.oscillation_at("backward")
    if osc is not None:
        data["oscillation"] = dict(osc)
        why = oscillation_text(osc, (a.t1_ns - a.t0_ns) / 1e9)
        if holds < plan.max_holds:
            data["window"] = "extended"
            return Decision.HOLD, f"{why}: dwell extended to tell them apart ({holds + 1}/{plan.max_holds})", data
        return Decision.TRIP, f"still sustained after {holds} extension(s): {why}; not stepping up", data
    if a.error or bw is None:
        why = a.error or "backward mode not identified"
        if holds < plan.max_holds:
            data["window"] = "fresh"
            return Decision.HOLD, why, data
        return Decision.GO, f"{why}; going on after {holds} hold(s) (acceleration limit still armed)", data
    verdicts = mode_verdicts(a, plan)
    data["modes"] = [v.to_json() for v in verdicts]
    data["mismatch"] = a.mismatch
    text = describe_modes(verdicts)
    bad = [v for v in verdicts if v.verdict in ("growing", "violated")]
    if bad:           # the damping interlock trips first; this stands when it is switched off
        return Decision.STOP, f"not stepping up: {text}", data
    if any(v.verdict == "undecided" for v in verdicts):
        if holds < plan.max_holds:
            data["window"] = "extended"
            return Decision.HOLD, (f"too uncertain to decide ({text}): dwell extended ({holds + 1}/"
                                   f"{plan.max_holds})"), data
        low = [v for v in verdicts if v.verdict == "undecided" and v.distance < 0]
        if low:
            return Decision.TRIP, (f"not cleared after {holds} extension(s) and below the limit ({text}): not "
                                   f"stepping up past a damping measured below the limit"), data
        if plan.on_undecided == "stop":
            return Decision.STOP, (f"not cleared after {holds} extension(s) ({text}): not stepping up "
                                   f"(acquisition.on_undecided: stop)"), data
        return Decision.GO, f"not cleared after {holds} extension(s) ({text}); stepping on as the plan says", data
    if next_v_m_s is None:
        return Decision.GO, f"last step assessed: {text}", data
    for source, vc, limit in (("predicted", None if prediction is None else prediction.v_crit_m_s,
                               plan.limits.margin_predicted_v_crit_m_s),
                              ("extrapolated", a.v_crit_extrapolated_m_s, plan.limits.margin_extrapolated_v_crit_m_s)):
        if vc is not None and limit is not None and vc - next_v_m_s < limit:
            return Decision.STOP, (f"the next step {next_v_m_s:g} m/s would leave a margin of "
                                   f"{vc - next_v_m_s:+.2f} m/s to the {source} V_crit {vc:.2f} m/s "
                                   f"(limit {limit:+.2f} m/s)"), data
    return Decision.GO, f"backward mode {100 * bw.damping_ratio:.2f} % damped at {a.v_m_s:.2f} m/s: {text}", data


def tap_impulse(step, prediction: PredictionSummary | None, limits, rpm: float) -> tuple[float, str]:
    """The impulse of an automatic tap at ``step`` [N.m.s], sized in force, and why (``""``: as planned).

    The plan's impulse, lowered until the predicted band-passed response at the step's test point
    (:attr:`PredictionSummary.taps`, linear in the impulse) stays below ``max_response_fraction`` of
    the acceleration limits, peak and RMS.
    """
    exc = step.excitation
    frac = getattr(exc, "max_response_fraction", None)
    if frac is None or prediction is None:
        return exc.impulse_N_m_s, ""
    pt = prediction.tap(step.v_m_s, rpm)
    if pt is None or not (pt.peak_per_N_m_s > 0 and pt.rms_per_N_m_s > 0):
        return exc.impulse_N_m_s, ""
    cap = frac * min(limits.accel_peak_rad_s2 / pt.peak_per_N_m_s, limits.accel_rms_rad_s2 / pt.rms_per_N_m_s)
    if cap >= exc.impulse_N_m_s:
        return exc.impulse_N_m_s, ""
    why = (f"tap sized to {cap:.5f} N.m.s (plan {exc.impulse_N_m_s:g}): the predicted response at "
           f"{step.v_m_s:.2f} m/s, {rpm:.0f} rpm is {cap * pt.peak_per_N_m_s:.2f} rad/s2 peak and "
           f"{cap * pt.rms_per_N_m_s:.2f} rad/s2 RMS, {100 * frac:.0f} % of the limits "
           f"{limits.accel_peak_rad_s2:g} and {limits.accel_rms_rad_s2:g} rad/s2")
    return cap, why


def band_for(plan, step, prediction: PredictionSummary | None, rpm: float,
             lo_factor: float = 0.6, hi_factor: float = 1.5, floor_hz: float = 0.3) -> tuple | None:
    """The identification band of a step: the plan's, else ``[0.6 f_min, 1.5 f_max]`` of the predicted
    whirl modes at the step (the updated model's once the ground test has updated it); None: the
    identification's default."""
    if plan.band_hz:
        return tuple(plan.band_hz)
    if prediction is None:
        return None
    f = []
    if step.phase == "ground":
        pt = prediction.tap(0.0, rpm)
        f = list(getattr(pt, "frequencies_hz", ()) or ())
    else:
        for name in WHIRL_MODES:
            pm = prediction.mode(name)
            if pm is not None:
                f.append(pm.at(step.v_m_s)[0])
    f = [x for x in f if x and math.isfinite(x) and x > 0]
    if not f:
        return None
    return (round(max(floor_hz, lo_factor * min(f)), 2), round(hi_factor * max(f), 2))


def hold_text(step_number: int, v_next: float, a: Assessment | None, plan, prediction) -> str:
    """The hold point's prompt: the last step's damping with its std, the margin, the mismatch flag."""
    head = f"HOLD before step {step_number} at {v_next:.2f} m/s"
    if a is None:
        body = "no tunnel step assessed yet"
        g = governing_margin(v_next, prediction, None)
    else:
        verdicts = mode_verdicts(a, plan)
        body = (f"step {a.step_index + 1} at {a.v_m_s:.2f} m/s: " + (describe_modes(verdicts) or "no whirl mode")
                + (" - MODEL MISMATCH" if a.mismatch else " - model agrees"))
        g = governing_margin(a.v_m_s, prediction, a.v_crit_extrapolated_m_s)
    margin = "no V_crit" if g is None else f"margin {g[0]:+.2f} m/s to the {g[1]} V_crit {g[2]:.2f} m/s"
    return f"{head}: {body}; {margin}. Type 'go' to step up or 'stop' to end the campaign"
