"""A scripted tunnel campaign on the digital twin, and the V_crit coverage study built on it.

The twin is driven directly through the simulated devices, as ``whirl run --backend sim`` drives it
but without the procedure runner (being reworked in parallel): spin up to 2000 rpm, then for each
tunnel speed of the demonstrator plan (7 m/s up in 0.5 m/s steps) settle (a fixed 8 s, the study's
history; ``settle="plan"``: as the plan settles, the pitot's mean reading over ``tunnel.settle_average_s``
within ``tunnel.tolerance_m_s`` of the setpoint for ``tunnel.settle_time_s``), tap the pylon with the
plan's impulse and record the plan's dwell of accelerometer, tachometer and tunnel readings. Each
window is identified (:func:`whirlrig.analysis.identify.identify` with the measured rpm, the
accelerometer channels and the nominal model's prediction at the measured speed) and the flutter
speed extrapolated from the steps so far with the nominal model's curve
(:func:`whirlrig.analysis.extrapolate.extrapolate_flutter`). The campaign stops, as the plan's
damping limit does, at the first step whose backward damping is identified at or below 0.2 %; and
as the procedure does on a sustained oscillation where the backward mode is predicted and no backward
mode (:func:`whirlrig.procedures.decisions.step_decision`): the dwell extended once, then the end.

A twin variant is the packaged ``flexible_pylon`` rig with a ``sim:`` truth the analysis does not
know: pylon stiffness and damping scales, turbulence intensity, seed. Its true V_crit comes from the
eigen-analysis of the twin's truth model (:func:`whirlrig.drivers.sim.twin.true_rig`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

PLAN_SPEEDS = tuple(np.round(np.arange(7.0, 13.01, 0.5), 2))
TAP_N_M_S = 0.004              # the demonstrator plan's sim_tap impulse
BAND_HZ = (0.8, 6.0)           # the plan's identification band
STOP_DAMPING = 0.002           # the plan's min_damping_ratio
MAX_HOLDS = 1                  # the plan's acquisition.max_holds (extensions of one step's dwell)
SETTLE_BAND_M_S = 0.15         # the plan's tunnel.tolerance_m_s: settle band |V - V_set|
SETTLE_TIME_S = 5.0            # the plan's tunnel.settle_time_s: time in the band before the tap
SETTLE_AVERAGE_S = 1.0         # the plan's tunnel.settle_average_s: the band on the pitot's mean over this
SETTLE_TIMEOUT_S = 120.0       # the plan's tunnel.settle_timeout_s
FIXED_SETTLE_S = 8.0           # the study's own settling (settle="fixed"): a wait after the setpoint
NOMINAL_TURBULENCE = 0.0015    # Table 5.1 (sim.tunnel.turbulence_intensity)


@dataclass(frozen=True)
class Variant:
    stiffness_scale: float
    damping_scale: float
    turbulence_scale: float
    seed: int


def variants(n: int, seed: int) -> list[Variant]:
    """``n`` twin variants drawn from ``seed``: stiffness 0.9-1.1, damping 0.6-1.5, turbulence 1-4 x."""
    rng = np.random.default_rng(seed)
    return [Variant(float(rng.uniform(0.9, 1.1)), float(rng.uniform(0.6, 1.5)), float(rng.uniform(1.0, 4.0)),
                    int(rng.integers(1, 2**31 - 1))) for _ in range(n)]


def variant_rig(base, v: Variant):
    """The rig with this variant's ``sim:`` truth (the ``--set`` overrides of the rig file)."""
    from whirlrig.base.config import load_rig

    return load_rig(base.get("_source"), [f"sim.stiffness_scale={v.stiffness_scale!r}",
                                          f"sim.damping_scale={v.damping_scale!r}", f"sim.seed={v.seed}",
                                          f"sim.tunnel.turbulence_intensity={NOMINAL_TURBULENCE * v.turbulence_scale!r}"])


def true_v_crit(rig, rpm: float = 2000.0) -> float:
    """V_crit of the twin's truth model (eigen-analysis, the twin's own blade model)."""
    from whirlrig.base.device_schema import SIM_SCHEMA, settings
    from whirlrig.drivers.sim.twin import true_rig
    from whirlrig.predictions.model import build_model, rpm_to_rad_s
    from whirlrig.predictions.predict import predict

    sim = settings(SIM_SCHEMA, rig.sim)
    truth = true_rig(rig, sim)
    model = build_model(truth, flexible=bool(sim.flexible_blades))
    return float(predict(model, np.arange(6.0, 16.01, 0.1), rpm_to_rad_s(rpm), rpm=rpm).v_crit_m_s)


def nominal_prediction(rig, rpm: float = 2000.0):
    """The nominal model's tracked modes over 6-15 m/s (what the analysis knows)."""
    from whirlrig.predictions.model import build_model, rpm_to_rad_s
    from whirlrig.predictions.predict import predict

    pred = predict(build_model(rig, flexible=False), np.arange(6.0, 15.01, 0.1), rpm_to_rad_s(rpm), rpm=rpm)
    return {m.name: m for m in pred.modes}


@dataclass(frozen=True, eq=False)
class Window:
    v_m_s: float
    rpm: float
    t_s: np.ndarray
    pitch: np.ndarray
    yaw: np.ndarray
    rpm_t: np.ndarray
    taps_s: tuple                  # the taps in the window (more than one: the dwell was extended)

    @property
    def tap_s(self) -> float:
        return self.taps_s[0]


def windows(rig, speeds=PLAN_SPEEDS, *, settle: str = "fixed", dwell_s: float = 30.0, seed: int | None = None):
    """Yield one :class:`Window` per tunnel speed: settle, tap, record ``dwell_s`` (module docstring).

    ``settle="fixed"``: tap :data:`FIXED_SETTLE_S` after the setpoint (the study as it has been run). The
    twin's tunnel answers with a time constant of 4 s, so the first step, from rest, is tapped with the
    tunnel still 0.9 m/s below its setpoint: the decay sees a lower speed than the window's mean reading
    and the step's damping reads 0.15-0.2 % high (40 windows at 7 m/s: z +2.1, against +0.0 when
    settled); the later 0.5 m/s steps are 0.07 m/s short. ``settle="plan"``: the procedure's settle
    (``procedures.machine``): the tap once the pitot's mean reading over :data:`SETTLE_AVERAGE_S` has
    stayed within :data:`SETTLE_BAND_M_S` of the setpoint for :data:`SETTLE_TIME_S`.

    ``send("extend")`` instead of ``next``: the dwell at the same speed is extended, as the procedure
    extends it (one more tap, one more ``dwell_s``), and the whole window is yielded again."""
    from whirlrig.drivers.rigset import open_rig_devices
    from whirlrig.drivers.speed_control import RotorSpeedControl, duty_map_from_motor

    devs = open_rig_devices(rig, "sim", seed=seed)
    try:
        for d in (devs.pwm, devs.tach, devs.accel, devs.tunnel):
            d.open()
        clk = devs.clock
        loop = RotorSpeedControl(devs.pwm, devs.tach, clk, feedforward=duty_map_from_motor(devs.twin.motor_constants, 24.0))
        loop.start(2000.0)

        def run(seconds, keep=None):
            for _ in range(int(round(seconds / 0.02))):
                clk.sleep(0.02)
                got = devs.poll()
                loop.update()
                if keep is not None:
                    keep += got

        def settle_in_band(v_set):
            in_band, waited, recent = 0.0, 0.0, []
            while in_band < SETTLE_TIME_S and waited < SETTLE_TIMEOUT_S:
                clk.sleep(0.02)
                got = devs.poll()
                loop.update()
                t, v = _column(got, "tunnel")
                if t.size:
                    recent = [(a, b) for a, b in recent + list(zip(t, v)) if a > t[-1] - SETTLE_AVERAGE_S]
                full = len(recent) > 1 and recent[-1][0] - recent[0][0] >= 0.9 * SETTLE_AVERAGE_S - 0.02
                ok = full and abs(float(np.mean([b for _, b in recent])) - v_set) <= SETTLE_BAND_M_S
                in_band = in_band + 0.02 if ok else 0.0
                waited += 0.02

        if settle not in ("fixed", "plan"):
            raise ValueError(f"settle must be 'fixed' or 'plan', got {settle!r}")
        run(15.0)
        for v in speeds:
            devs.tunnel.set_speed(float(v))
            if settle == "plan":
                settle_in_band(float(v))
            else:
                run(FIXED_SETTLE_S)
            got: list = []
            taps: list = []
            while True:
                devs.twin.tap(TAP_N_M_S, TAP_N_M_S)
                taps.append(clk.now_ns() / 1e9)
                run(dwell_s, got)
                if (yield _window(got, float(v), tuple(taps))) != "extend":
                    break
        loop.stop()
    finally:
        devs.close()


def _window(got, v_set: float, taps: tuple) -> Window:
    acc = [b for b in got if getattr(b, "channel", "") == "accel"]
    t = np.concatenate([b.t_ns for b in acc]) / 1e9
    vals = np.concatenate([b.values[:, :2] for b in acc])
    tt, rr = _column(got, "tach.rpm")
    _tv, tun = _column(got, "tunnel")
    if tt.size == 0:
        tt, rr = np.array([t[0]]), np.array([2000.0])
    return Window(float(np.mean(tun)) if tun.size else v_set, float(np.mean(rr)), t, vals[:, 0], vals[:, 1],
                  np.interp(t, tt, rr), taps)


def _column(samples, channel: str):
    """Times [s] and first values of the samples and batches of one channel."""
    ts, vs = [], []
    for s in samples:
        if getattr(s, "channel", "") != channel:
            continue
        ts.append(np.atleast_1d(np.asarray(s.t_ns, float)) / 1e9)
        v = np.asarray(s.values, float)
        vs.append(v[:, 0] if v.ndim == 2 else np.atleast_1d(v)[:1])
    if not ts:
        return np.zeros(0), np.zeros(0)
    return np.concatenate(ts), np.concatenate(vs)


@dataclass
class CampaignResult:
    variant: Variant
    v_crit_true: float
    steps: list = field(default_factory=list)         # StepModes used
    extrapolations: list = field(default_factory=list)  # after each step
    identifications: list = field(default_factory=list)
    stopped_on_oscillation: bool = False               # a sustained oscillation at the backward mode ended it

    @property
    def final(self):
        return self.extrapolations[-1] if self.extrapolations else None

    @property
    def covered(self) -> bool:
        ex = self.final
        return ex is not None and ex.v_crit_m_s is not None and ex.interval_m_s[0] <= self.v_crit_true <= ex.interval_m_s[1]

    @property
    def error_m_s(self) -> float:
        ex = self.final
        return math.nan if ex is None or ex.v_crit_m_s is None else ex.v_crit_m_s - self.v_crit_true


def uniform(t, x):
    """Device timestamps jitter: the samples on a uniform grid (as ``whirl identify`` reads an MCAP)."""
    dt = float(np.median(np.diff(t)))
    tu = t[0] + dt * np.arange(int((t[-1] - t[0]) / dt) + 1)
    return tu, [np.interp(tu, t, a) for a in x]


def run_campaign(base_rig, v: Variant, prediction=None, *, dwell_s: float = 30.0, settle: str = "fixed") -> CampaignResult:
    """One campaign on a twin variant (module docstring)."""
    from whirlrig.analysis.extrapolate import StepModes, extrapolate_flutter
    from whirlrig.analysis.identify import identify

    rig = variant_rig(base_rig, v)
    prediction = prediction or nominal_prediction(base_rig)
    out = CampaignResult(v, true_v_crit(rig))
    gen = windows(rig, dwell_s=dwell_s, seed=v.seed, settle=settle)
    w, extensions = next(gen, None), 0
    while w is not None:
        pred_at = [dict(frequency_hz=float(np.interp(w.v_m_s, m.v_m_s, m.frequency_hz)),
                        damping_ratio=float(np.interp(w.v_m_s, m.v_m_s, m.damping_ratio)), whirl=name)
                   for name, m in prediction.items()]
        t, (p, y, r) = uniform(w.t_s, (w.pitch, w.yaw, w.rpm_t))
        res = identify(t, {"pitch_acc_rad_s2": p, "yaw_acc_rad_s2": y}, band_hz=BAND_HZ, rpm=r, prediction=pred_at,
                       taps_s=list(w.taps_s))
        out.identifications.append(res)
        b, f = res.backward, res.forward
        if b is None and any(o.near_mode == "backward" for o in res.oscillations):
            # a sustained oscillation where the backward mode is predicted: the procedure extends the dwell
            # once (the plan's max_holds) and stops the rig if it is still there (procedures.decisions)
            if extensions < MAX_HOLDS:
                w, extensions = _send(gen, "extend"), extensions + 1
                continue
            out.stopped_on_oscillation = True
            break
        if b is not None:
            out.steps.append(StepModes(w.v_m_s, w.rpm, b, f))
            out.extrapolations.append(extrapolate_flutter(out.steps, prediction=prediction.get("backward"),
                                                          n_bootstrap=200))
            if b.damping_ratio <= STOP_DAMPING:
                break
        w, extensions = _send(gen, None), 0
    gen.close()
    return out


def _send(gen, what):
    try:
        return gen.send(what)
    except StopIteration:
        return None
