"""The digital twin: one physics object shared by every simulated device, stepped on the SimClock.

Each physics step (dt = 1 / accelerometer sample rate, 2 ms by default), in order:

1. PWM firmware: watchdog and protections (``firmware.PwmFirmware.tick``), mean
   motor voltage duty x U_supply.
2. Tunnel: first-order mean speed, turbulence (``tunnel.TunnelPhysics``).
3. Motor: rotor speed and angle with the propeller torque as load (``motor.DcMotor``).
4. Tachometer: a pulse when a magnet (three, each with its spacing error) passes the
   sensor, the crossing time interpolated in the step, plus jitter; the device
   counter is a free-running 32-bit microsecond clock with a random start.
5. Whirl: exact ZOH step of the model's state matrix at the current (V, rpm), forced
   by the gust moments (gust angles times the model's aerodynamic stiffness); taps are impulses.
6. Accelerometers: theta'', psi'' at the step's start to specific force at each
   sensor (a_z = g + r theta'', a_y = -r psi''), plus 1P and 3P rotor vibration
   (amplitudes scale with rpm^2) and white noise, to raw int16 counts with the rig
   file's calibration. Kept per step, converted to CAN frames when a backend drains them.

The twin never sleeps and holds no module state; everything random comes from
``numpy.random.default_rng(seed)`` split into one stream per component, so a run
is reproducible. A lock serialises the physics against the wire emulators'
threads (``drivers/sim/wire.py``).
"""

from __future__ import annotations

import bisect
import math
import threading
from typing import Any

import numpy as np

from ...base.clock import SimClock
from ...base.errors import ConfigError, ModelError, RigError
from ..accel import DATA_ID_BASE, G0, ST_OVERRANGE, TIME_ID_BASE, FrameBlock, NodeCalibration, nodes_from_cfg
from ...base.device_schema import SIM_SCHEMA, device_settings, settings
from ..tunnel import air_density
from .faults import SimFaults
from .firmware import PwmFirmware, TunnelFirmware
from .motor import DcMotor, MotorConstants
from .tunnel import TunnelPhysics
from .whirl import WhirlDynamics

__all__ = ["RigTwin", "true_rig", "build_twin_model"]

U32 = 1 << 32


def _truth_changes(sim) -> dict:
    tr = sim.get("truth")
    got = {"stiffness x": float(sim.stiffness_scale), "damping x": float(sim.damping_scale)}
    if tr is not None:
        got.update({"pylon": tr.pylon_model, "clamp stiffness x": float(tr.clamp_stiffness_scale),
                    "tip inertia x": float(tr.tip_inertia_scale), "spin inertia x": float(tr.spin_inertia_scale),
                    "lift": tr.unsteady_lift})
    neutral = {"stiffness x": 1.0, "damping x": 1.0, "pylon": "as_rig", "clamp stiffness x": 1.0,
               "tip inertia x": 1.0, "spin inertia x": 1.0, "lift": "as_rig"}
    return {k: v for k, v in got.items() if v != neutral[k]}


def true_rig(rig, sim) -> Any:
    """The rig as the twin's truth: the ``sim`` section's deviations from the rig file.

    torsion_spring truth: K_theta, K_psi x ``stiffness_scale``, C x ``damping_scale`` (as before).
    beam truth (``sim.truth.pylon_model: beam`` or the rig's own beam): the tube's E x ``stiffness_scale``,
    the clamp stiffness 1 / c x ``truth.clamp_stiffness_scale``, the tip bodies' transverse and spin inertias
    x ``truth.tip_inertia_scale`` / ``spin_inertia_scale``, the modal damping ratios x ``damping_scale``
    (from the thesis's C_theta where the rig gives none). ``truth.unsteady_lift`` sets the blade lift.
    """
    changes = _truth_changes(sim)
    if not changes:
        return rig
    from ...base.config import rig_from_dict
    from ...base.schema import plain_data

    d = plain_data(rig.to_dict())
    src = str(rig.get("_source", "<rig>"))
    tr = sim.get("truth")
    p = d["pylon"]
    if tr is not None and tr.pylon_model != "as_rig":
        p["model"] = tr.pylon_model
    if tr is not None and tr.unsteady_lift != "as_rig":
        d["aero"]["unsteady_lift"] = tr.unsteady_lift
    if p.get("model") == "beam":
        _beam_truth(rig, p, sim)
    else:
        _spring_truth(rig, p, sim)
    base = src.split(" (with")[0]
    text = ", ".join(f"{k}{v}" if k.endswith(" x") else f"{k} {v}" for k, v in changes.items())
    return rig_from_dict(d, f"{base} (with sim truth: {text})")


def _spring_truth(rig, p: dict, sim) -> None:
    from ...predictions.pylon import pylon_figures

    ks, cs = float(sim.stiffness_scale), float(sim.damping_scale)
    py = pylon_figures(rig.pylon)
    p["stiffness_pitch_Nm_rad"] = py.stiffness_pitch_Nm_rad * ks
    p["stiffness_yaw_Nm_rad"] = py.stiffness_yaw_Nm_rad * ks
    p["damping_pitch_N_m_s_rad"] = py.damping_pitch_N_m_s_rad * cs
    p["damping_yaw_N_m_s_rad"] = py.damping_yaw_N_m_s_rad * cs


def _beam_truth(rig, p: dict, sim) -> None:
    from ...predictions.geometry import propeller_inertia, rotor_from_rig
    from ...predictions.inputs import pylon_inputs, thesis_damping_ratio

    tr = sim.get("truth")
    p.pop("stiffness_pitch_Nm_rad", None)
    p.pop("stiffness_yaw_Nm_rad", None)
    p["material"]["young_Pa"] = float(p["material"]["young_Pa"]) * float(sim.stiffness_scale)
    cks = float(tr.clamp_stiffness_scale) if tr is not None else 1.0
    p["clamp_compliance_rad_N_m"] = float(p.get("clamp_compliance_rad_N_m", 0.0)) / cks
    ti = float(tr.tip_inertia_scale) if tr is not None else 1.0
    si = float(tr.spin_inertia_scale) if tr is not None else 1.0
    for b in p.get("tip_bodies") or []:
        b["transverse_inertia_kg_m2"] = float(b.get("transverse_inertia_kg_m2", 0.0)) * ti
        b["spin_inertia_kg_m2"] = float(b.get("spin_inertia_kg_m2", 0.0)) * si
        b["polar_inertia_kg_m2"] = max(float(b.get("polar_inertia_kg_m2", 0.0)), b["spin_inertia_kg_m2"])
    z1, z2 = p.get("modal_damping_ratio_1"), p.get("modal_damping_ratio_2")
    if z1 is None:
        inertia = propeller_inertia(rotor_from_rig(rig))
        z1 = thesis_damping_ratio(pylon_inputs(rig), inertia.mass_kg, inertia.J2_kg_m2)
    z2 = z1 if z2 is None else z2
    cs = float(sim.damping_scale)
    p["modal_damping_ratio_1"] = float(z1) * cs
    p["modal_damping_ratio_2"] = float(z2) * cs


def build_twin_model(rig, sim):
    """The whirl model of the twin's truth (``sim.model``: auto, prediction, standin)."""
    truth = true_rig(rig, sim)
    from .standin import standin_from_rig

    if sim.model == "standin":
        return standin_from_rig(truth), "standin"
    try:
        from ...predictions.model import build_model

        model = build_model(truth, flexible=bool(sim.flexible_blades))
        model.state_space(5.0, 2000.0 * math.pi / 30.0)      # fails early if the model cannot run
        return model, "prediction"
    except (ImportError, RigError, ArithmeticError, ValueError, KeyError, AttributeError) as err:
        if sim.model == "prediction":
            raise ModelError(f"the twin cannot build the prediction model: {err}") from err
        return standin_from_rig(truth), f"standin (prediction model unavailable: {type(err).__name__}: {err})"


class RigTwin:
    """The simulated rig. Create it on a :class:`SimClock`; it steps itself on every advance.

    Parameters
    ----------
    rig : the validated rig (``load_rig``); needs a ``devices:`` section (calibration, motor)
    clock : the run's SimClock
    seed : overrides ``sim.seed``
    model : a whirl model object (``state_space(v, omega)``); default from ``sim.model``
    """

    def __init__(self, rig, clock: SimClock, seed: int | None = None, model: Any = None):
        if not hasattr(clock, "on_advance"):
            raise TypeError("the digital twin needs a SimClock (simulated time), got " + type(clock).__name__)
        if rig.get("devices") is None:
            raise ConfigError(rig.get("_source", "<rig>"), "devices",
                              "a devices: section (URLs, calibration, motor constants) to simulate the rig",
                              missing=True)
        self.rig = rig
        self.clock = clock
        self.sim = sim = settings(SIM_SCHEMA, rig.get("sim"), f"{rig.get('_source', '<rig>')}: sim")
        self.pwm_cfg = device_settings(rig, "pwm")
        self.tach_cfg = device_settings(rig, "tach")
        self.tunnel_cfg = device_settings(rig, "tunnel")
        self.accel_cfg = device_settings(rig, "accel")
        self.seed = int(sim.seed if seed is None else seed)
        streams = [np.random.default_rng(s) for s in np.random.SeedSequence(self.seed).spawn(6)]
        rng_misc, rng_tunnel, rng_tach, rng_accel, rng_dp, _ = streams
        self.lock = threading.RLock()

        # time base: step k at t0 + k dt
        fs = float(self.accel_cfg.sample_rate_hz)
        self.dt_ns = int(round(1e9 / fs))
        self.dt = self.dt_ns / 1e9
        self.t0_ns = clock.now_ns()
        self._k = 0

        # 1 PWM controller
        self.pwm_fw = PwmFirmware(supply_V=float(self.pwm_cfg.supply_V), current_limit_A=float(sim.motor.current_limit_A))
        # 2 tunnel
        tc = self.tunnel_cfg
        self.air_density = air_density(float(tc.ambient_pressure_Pa), float(tc.ambient_temperature_K))
        self.tunnel = TunnelPhysics(
            rng_tunnel, time_constant_s=sim.tunnel.time_constant_s, turbulence_intensity=sim.tunnel.turbulence_intensity,
            turbulence_time_scale_s=sim.tunnel.turbulence_time_scale_s, min_speed_m_s=tc.min_speed_m_s,
            max_speed_m_s=tc.max_speed_m_s, density_kg_m3=self.air_density, pitot_coefficient=tc.pitot_coefficient,
            dp_noise_Pa=sim.tunnel.dp_noise_Pa)
        self.gust_scale = float(sim.tunnel.gust_scale)
        self._rng_dp = rng_dp
        self._last_dp = 0.0
        self.tunnel_fw = TunnelFirmware(self.tunnel, dp_source=lambda: self._last_dp)
        self._dp_every = max(int(round(fs / float(sim.tunnel.dp_rate_hz))), 1)
        # 3 motor
        m = self.pwm_cfg.motor
        self.motor_constants = MotorConstants(m.back_emf_V_s_rad, m.resistance_ohm, m.rotor_inertia_kg_m2,
                                              m.propeller_inertia_kg_m2, m.friction_Nm, m.viscous_Nm_s_rad)
        self.motor = DcMotor(self.motor_constants, torque_scale=sim.motor.torque_scale)
        # 4 tachometer
        mag = int(self.tach_cfg.magnets_per_rev)
        err = list(sim.tach.spacing_error_deg) + [0.0] * mag
        self.magnet_angles = np.array([2 * math.pi * i / mag + math.radians(err[i]) for i in range(mag)])
        self.tach_jitter_s = float(sim.tach.jitter_s)
        self.tach_glitch_rate = float(sim.tach.glitch_rate_hz)
        self.tach_signal = True
        self._rng_tach = rng_tach
        self.tach_offset_us = int(rng_misc.integers(0, U32))
        self._next_magnet = 0
        self._next_angle = float(self.magnet_angles[0])
        self._pulses: list[int] = []
        # 5 whirl
        if model is None:
            model, self.model_source = build_twin_model(rig, sim)
        else:
            self.model_source = "given"
        self.model = model
        w = sim.whirl
        self.whirl = WhirlDynamics(model, self.dt, w.grid_speed_step_m_s, w.grid_rpm_step, w.aero_min_rpm,
                                   w.amplitude_limit_rad)
        self.tap_duration_s = float(sim.tap_duration_s)
        # 6 accelerometers
        self.nodes: list[NodeCalibration] = nodes_from_cfg(self.accel_cfg, "accel")
        ac = sim.accel
        self.accel_noise = float(ac.noise_m_s2)
        self.vib_1p = float(ac.vibration_1p_m_s2)
        self.vib_3p = float(ac.vibration_3p_m_s2)
        self.accel_clock_ppm = float(ac.clock_ppm)
        self.gravity = float(rig.air.gravity_m_s2)
        self._rng_accel = rng_accel
        self.accel_t0_us = int(rng_misc.integers(0, U32))
        self.time_frame_every = int(self.accel_cfg.time_frame_every)
        self._axes = self._axis_map()
        self._positions = np.array([nd.position_m for nd in self.nodes])[None, :]
        self._cal_gain = np.array([np.asarray(nd.axis_signs, float) * nd.sensitivity_lsb_per_g / G0
                                   for nd in self.nodes])[None, :, :]
        self._cal_offset = np.array([np.asarray(nd.offset_lsb, float) for nd in self.nodes])[None, :, :]
        self._acc_blocks: list = []         # per block: k, (theta'', psi''), rotor angle, omega
        self._acc_count = 0
        self._acc_cap = int(30 * fs)
        self.accel_dropped = 0
        self._dp: list[tuple[int, float]] = []

        self._listeners: list = []
        self.faults = SimFaults(self)        # fault-injection points of the safety matrix (drivers/sim/faults.py)
        clock.on_advance(self._on_advance)

    # -- configuration helpers -------------------------------------------------------------------
    def _axis_map(self) -> tuple[int, int, int]:
        ax = {"x": 0, "y": 1, "z": 2}
        iz, iy = ax[self.accel_cfg.pitch_axis], ax[self.accel_cfg.yaw_axis]
        ix = ({0, 1, 2} - {iz, iy}).pop()
        return ix, iy, iz

    def on_step_block(self, fn) -> None:
        """Call ``fn(now_ns)`` after the twin caught up with a clock advance (wire emulators)."""
        self._listeners.append(fn)

    # -- time ------------------------------------------------------------------------------------
    MAX_BLOCK = 50

    def _on_advance(self, now_ns: int) -> None:
        with self.lock:
            due = (now_ns - self.t0_ns) // self.dt_ns - self._k
            while due > 0:
                n = self._until_watchdog(min(due, self.MAX_BLOCK))
                self._block(n)
                due -= n
        for fn in self._listeners:
            fn(now_ns)

    def _until_watchdog(self, n: int) -> int:
        """Shorten a block so that the watchdog trips on the step where it would."""
        fw = self.pwm_fw
        if fw.enabled and fw.last_rx_ns is not None:
            trip = fw.last_rx_ns + fw.watchdog_ns        # trips at the first step after this time
            t_start = self.t0_ns + self._k * self.dt_ns
            if trip >= t_start:
                steps = (trip - t_start) // self.dt_ns + 1
                if steps < n:
                    return max(int(steps), 1)
        return n

    @property
    def t_ns(self) -> int:
        """Time of the next physics step."""
        return self.t0_ns + self._k * self.dt_ns

    # -- n physics steps ------------------------------------------------------------------------------
    def _block(self, n: int) -> None:
        """n steps. Host commands only arrive between clock advances, so the PWM voltage and
        the tunnel setpoint are constant over a block; the whirl operating point is taken at
        the block's start (at most 0.1 s, 50 steps)."""
        k0 = self._k
        t_start = self.t0_ns + k0 * self.dt_ns
        dt = self.dt
        # 1 PWM controller
        fw = self.pwm_fw
        fw.tick(t_start)
        volt = fw.output_voltage()
        # 2 tunnel
        v_mean, v_pitot, gust_angles = self.tunnel.run_block(n, dt)
        # 3 motor
        angles, omegas = self.motor.run_block(n, dt, volt, v_pitot)
        fw.motor_current_A = self.motor.current_A
        # 4 tachometer pulses: a magnet crossing in step j, angle interpolated in the step
        a_end = angles[-1]
        while self._next_angle <= a_end:
            j = bisect.bisect_left(angles, self._next_angle) - 1
            j = min(max(j, 0), n - 1)
            span = angles[j + 1] - angles[j]
            frac = (self._next_angle - angles[j]) / span if span > 0 else 1.0
            t_p = t_start + (j + frac) * self.dt_ns
            if self.tach_jitter_s > 0:
                t_p += self._rng_tach.normal(0.0, self.tach_jitter_s * 1e9)
            if self.tach_signal:
                self._pulses.append(int(round(t_p / 1000.0)))
            self._next_magnet += 1
            rev, m = divmod(self._next_magnet, len(self.magnet_angles))
            self._next_angle = 2 * math.pi * rev + float(self.magnet_angles[m])
        if self.tach_glitch_rate > 0 and self.tach_signal:
            for _ in range(int(self._rng_tach.poisson(self.tach_glitch_rate * dt * n))):
                self._pulses.append(int(round((t_start + self._rng_tach.random() * n * self.dt_ns) / 1000.0)))
            self._pulses.sort()
        # 5 whirl
        self.whirl.set_operating_point(float(v_mean[0]), omegas[0] * 30.0 / math.pi)
        u_gust = gust_angles @ (self.gust_scale * self.whirl.gust_matrix()).T
        acc = self.whirl.run_block_outputs(u_gust)
        # 6 accelerometers (converted to counts when drained)
        self._acc_blocks.append((np.arange(k0, k0 + n), acc, np.asarray(angles[:-1]), np.asarray(omegas[:-1])))
        self._acc_count += n
        while self._acc_count > self._acc_cap and len(self._acc_blocks) > 1:
            self._acc_count -= len(self._acc_blocks.pop(0)[0])
            self.accel_dropped += 1
        # pitot samples
        first = (-k0) % self._dp_every
        for j in range(first, n, self._dp_every):
            v = float(v_pitot[j])
            self._last_dp = 0.5 * self.tunnel.C * self.tunnel.rho * v * abs(v) + \
                self.tunnel.dp_noise * float(self._rng_dp.standard_normal())
            self._dp.append((t_start + j * self.dt_ns, self._last_dp))
        self._k = k0 + n

    def _measured_dp(self) -> float:
        v = self.tunnel.speed
        return 0.5 * self.tunnel.C * self.tunnel.rho * v * abs(v) + self.tunnel.dp_noise * float(self._rng_dp.standard_normal())

    # -- what the devices read -----------------------------------------------------------------------
    def device_us(self, t_ns: int) -> int:
        """The tachometer's 32-bit microsecond counter at host time t_ns."""
        return (int(t_ns) // 1000 + self.tach_offset_us) % U32

    def take_pulses(self) -> tuple[list[int], int]:
        """Pulses since the last call (raw 32-bit device us) and the device's time now."""
        with self.lock:
            p, self._pulses = self._pulses, []
            now = self.clock.now_ns()
        return [(t + self.tach_offset_us) % U32 for t in p], self.device_us(now)

    def take_dp(self) -> list[tuple[int, float]]:
        with self.lock:
            d, self._dp = self._dp, []
        return d

    def take_accel(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Samples since the last call: index (n,), raw counts (n, nodes, 3) int16, status (n, nodes)."""
        with self.lock:
            blocks, self._acc_blocks = self._acc_blocks, []
            self._acc_count = 0
        k = len(self.nodes)
        if not blocks:
            return np.zeros(0, np.int64), np.zeros((0, k, 3), np.int16), np.zeros((0, k), np.int64)
        if len(blocks) == 1:
            idx, acc, ang, om = blocks[0]
        else:
            idx = np.concatenate([b[0] for b in blocks])
            acc = np.concatenate([b[1] for b in blocks])
            ang = np.concatenate([b[2] for b in blocks])
            om = np.concatenate([b[3] for b in blocks])
        n = idx.shape[0]
        # rig-frame specific force at each sensor (n, k, 3): a_z = g + u_z0'' + r theta'', a_y = u_y0'' - r psi''
        scale = (om * (30.0 / (2000.0 * math.pi))) ** 2
        v1y = self.vib_1p * scale * np.sin(ang)
        v1z = self.vib_1p * scale * np.cos(ang)
        v3 = self.vib_3p * scale * np.cos(3.0 * ang + 0.7)
        r = self._positions
        ix, iy, iz = self._axes
        a = self._rng_accel.standard_normal((n, k, 3)) * self.accel_noise
        a[:, :, ix] += (0.5 * v3)[:, None]
        # a point of the tip body at r: u_z = u_z0 + r theta, u_y = u_y0 - r psi (Structure.outputs)
        a[:, :, iy] += -acc[:, 1:2] * r + acc[:, 3:4] + (v1y + 0.3 * v3)[:, None]
        a[:, :, iz] += self.gravity + acc[:, 0:1] * r + acc[:, 2:3] + (v1z + 0.3 * v3)[:, None]
        # to counts with each node's calibration (inverse of NodeCalibration.to_m_s2)
        counts = np.rint(a * self._cal_gain + self._cal_offset)
        over = np.any((counts > 32767) | (counts < -32768), axis=2)
        raw = np.clip(counts, -32768, 32767).astype(np.int16)
        status = np.where(over, ST_OVERRANGE, 0).astype(np.int64)
        return idx, raw, status

    def accel_time_us(self, idx: np.ndarray) -> np.ndarray:
        """The nodes' sample clock (32-bit us) at sample indices ``idx``."""
        period_us = self.dt_ns / 1000.0 * (1.0 + self.accel_clock_ppm * 1e-6)
        return (self.accel_t0_us + np.rint(idx * period_us).astype(np.int64)) % U32

    def take_accel_frames(self) -> FrameBlock:
        """The accelerometer samples since the last call as CAN frames (drivers/accel.py layout),
        in bus order: for each sample, the time frames (if due) then one data frame per node."""
        idx, raw, status = self.take_accel()
        n, k = raw.shape[0], len(self.nodes)
        if n == 0:
            return FrameBlock.empty()
        node_ids = np.array([nd.node_id for nd in self.nodes], np.int64)
        # data frames
        d = np.zeros((n, k, 8), np.uint8)
        d[:, :, 0] = (idx % 256)[:, None]
        d[:, :, 1] = status
        d[:, :, 2:] = raw.astype("<i2").view(np.uint8).reshape(n, k, 6)
        d_ids = np.broadcast_to(DATA_ID_BASE + node_ids, (n, k))
        d_key = np.broadcast_to(idx[:, None] * 2 + 1, (n, k))
        # time frames
        tsel = np.nonzero(idx % self.time_frame_every == 0)[0]
        tf = np.zeros((tsel.size, k, 8), np.uint8)
        if tsel.size:
            t_us = self.accel_time_us(idx[tsel])
            tf[:, :, 0:4] = t_us.astype("<u4").view(np.uint8).reshape(-1, 1, 4)
            tf[:, :, 4:8] = (idx[tsel] % U32).astype("<u4").view(np.uint8).reshape(-1, 1, 4)
        t_ids = np.broadcast_to(TIME_ID_BASE + node_ids, (tsel.size, k))
        t_key = np.broadcast_to(idx[tsel][:, None] * 2, (tsel.size, k))
        ids = np.concatenate([t_ids.reshape(-1), d_ids.reshape(-1)])
        key = np.concatenate([t_key.reshape(-1), d_key.reshape(-1)])
        data = np.concatenate([tf.reshape(-1, 8), d.reshape(-1, 8)])
        order = np.argsort(key, kind="stable")
        return FrameBlock(ids[order].astype(np.int64), data[order], np.full(ids.size, 8, np.int64))

    # -- operator actions and truth --------------------------------------------------------------------
    def tap(self, pitch_N_m_s: float = 0.0, yaw_N_m_s: float = 0.0) -> None:
        """A tap on the pylon: angular impulse [N.m.s] on pitch and yaw, as a lateral force at the motor
        (the model's ``tap_vectors``), lasting ``sim.tap_duration_s`` (``WhirlDynamics.impulse``).

        Decided: a tap is not a Dirac impulse. A hammer stays in contact for 5-10 ms (a hand for 20-30 ms);
        an ideal impulse also excites the blade modes (the first flap near 220 Hz), whose accelerations
        (omega^2 times a tiny deflection) tripped the acceleration interlock on the flexible-blade twin
        (71 rad/s2 band-passed against a limit of 10, 6 rad/s2 for the rigid blades). A half-sine contact
        of 10 ms (default; 7 ms or more puts the first zero of its spectrum, 1.5 / duration, below the flap)
        keeps the whirl modes' response and leaves the blades quiet (6.2 rad/s2 with flexible blades)."""
        with self.lock:
            self.whirl.impulse(pitch_N_m_s, yaw_N_m_s, self.tap_duration_s)

    def set_tach_signal(self, present: bool) -> None:
        """Unplug (False) or plug back (True) the tachometer's sensor."""
        with self.lock:
            self.tach_signal = bool(present)

    def inject_tach_glitch(self, delay_s: float = 0.0) -> None:
        """One spurious pulse ``delay_s`` after the current time."""
        with self.lock:
            self._pulses.append(int(round((self.clock.now_ns() + delay_s * 1e9) / 1000.0)))
            self._pulses.sort()

    @property
    def rpm(self) -> float:
        return self.motor.omega * 30.0 / math.pi

    @property
    def tunnel_speed_m_s(self) -> float:
        return self.tunnel.v_mean

    def truth(self) -> dict:
        """The true state now (for tests and the CLI): rpm, tunnel speed, pylon angles, eigenvalues."""
        with self.lock:
            ev = self.whirl.eigenvalues(self.tunnel.v_mean, self.rpm)
            return {"t_ns": self.t_ns, "rpm": self.rpm, "tunnel_m_s": self.tunnel.v_mean, "theta_rad": self.whirl.theta,
                    "psi_rad": self.whirl.psi, "duty_percent": self.pwm_fw.applied_duty,
                    "motor_current_A": self.motor.current_A, "eigenvalues": ev, "model": self.model_source}
