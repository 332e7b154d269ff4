"""Schemas of the rig file's ``devices:`` and ``sim:`` sections (imported by ``rig/config.py``).

Both sections are optional (a rig used only for predictions, such as
``gaudemaris_test_case.yaml``, has neither). Inside them, every key has a
default except the device URLs and the accelerometer nodes. :func:`settings`
returns a section with all defaults filled in, also for missing sub-sections.
"""

from __future__ import annotations

import re
from typing import Any, Mapping

from .schema import Field, Frozen, ListOf, Section, freeze, validate

__all__ = ["DEVICES_SCHEMA", "SIM_SCHEMA", "DEVICE_SCHEMAS", "settings", "device_settings", "default_nodes"]

F, S = Field, Section

_SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*$")


def _url_check(kind: str):
    """The form of a device URL, ``scheme://...``. Which schemes exist is the driver registry's to say
    (plug-ins add theirs through entry points), so the scheme itself is checked where the devices are
    built (``whirlrig.drivers.rigset.check_device_urls``: the file, the key and the registered schemes)."""
    def check(v: str) -> str | None:
        scheme = v.split("://", 1)[0] if "://" in v else ""
        if not _SCHEME.match(scheme):
            return (f"a device URL scheme://... for {kind} (e.g. sim://, serial:///dev/ttyACM0?baud=115200, "
                    "can://socketcan/can0)")
        return None

    return check


def _signs(v) -> str | None:
    if len(v) != 3 or any(x not in (-1.0, 1.0) for x in v):
        return "three axis signs, each 1 or -1"
    return None


def _three(v) -> str | None:
    return None if len(v) == 3 else "three numbers (x, y, z)"


def _spacing(v) -> str | None:
    return None if all(abs(x) < 30.0 for x in v) else "spacing errors below 30 deg"


_TIMEOUT = dict(minimum=0.001, maximum=5.0, why="a serial or CAN answer takes milliseconds; beyond 5 s the "
                                                 "safety loop would wait on a dead device")
_RETRIES = dict(nonneg=True, maximum=10, why="each retry waits a timeout; more only delays the fault")
_BAUD = dict(minimum=300, maximum=4_000_000, why="serial rates: 300 baud to 4 Mbaud (USB CDC); Section 5.4: 115200")
_SMALL_TORQUE = dict(nonneg=True, maximum=1.0, why="friction of a small DC motor and its bearings: mN.m")

_motor = S({
    "back_emf_V_s_rad": F("float", minimum=1e-4, maximum=1.0, required=False, default=0.0382,
                          doc="k_e = k_t; 0.0382 gives 6000 rpm no-load at 24 V (Table 5.2)",
                          why="small DC motors: 0.005-0.5 V.s/rad"),
    "resistance_ohm": F("float", minimum=1e-3, maximum=100.0, required=False, default=0.6, doc="armature resistance",
                        why="10 W-1 kW DC motors: 0.01-20 ohm"),
    "rotor_inertia_kg_m2": F("float", minimum=1e-7, maximum=1e-2, required=False, default=5.0e-5,
                             doc="motor rotor, propeller adapter and magnet support",
                             why="the rotor of a 10 W-1 kW DC motor; Table 5.2's motor about 5e-5"),
    "propeller_inertia_kg_m2": F("float", minimum=1e-7, maximum=10.0, required=False, default=880.01e-6,
                                 doc="J1, eq. 3.50", why="a 10 cm model propeller to a 2 m one; thesis 8.8e-4"),
    "friction_Nm": F("float", required=False, default=0.005, **_SMALL_TORQUE),
    "viscous_Nm_s_rad": F("float", nonneg=True, maximum=0.01, required=False, default=1.0e-5,
                          why="bearing and air drag of the motor: 1e-5 N.m.s/rad is 2 mN.m at 2000 rpm"),
}, required=False, doc="DC motor constants (feed-forward map and the twin)")

PWM_SCHEMA = S({
    "url": F("str", check=_url_check("pwm"), doc="sim:// or serial:///dev/ttyACM0?baud=115200"),
    "supply_V": F("float", minimum=5.0, maximum=48.0, required=False, default=24.0,
                  why="the controller's 12-48 V systems (Table 5.4); it does not run below 5 V"),
    "max_duty_percent": F("float", positive=True, maximum=100.0, required=False, default=90.0,
                          why="a duty cycle is at most 100 %"),
    "slew_limit_percent_s": F("float", minimum=0.1, maximum=1000.0, required=False, default=20.0,
                              doc="driver-side duty ramp", why="1000 %/s sweeps the whole range in 0.1 s"),
    "heartbeat_period_s": F("float", minimum=0.01, maximum=2.0, required=False, default=0.2,
                            why="faster than the controller's watchdog, heartbeat_timeout_s (checked by the driver)"),
    "heartbeat_timeout_s": F("float", minimum=0.05, maximum=10.0, required=False, default=1.0,
                             doc="controller drops the PWM to 0 after this host silence",
                             why="long enough for a busy host, short enough to stop the motor within seconds"),
    "status_period_s": F("float", minimum=0.005, maximum=1.0, required=False, default=0.1,
                         why="the controller's STAT rate: 1-200 Hz"),
    "timeout_s": F("float", required=False, default=0.05, doc="per request attempt", **_TIMEOUT),
    "retries": F("int", required=False, default=3, **_RETRIES),
    # the read-back check (drivers/pwm.py): STAT's applied duty within this of the command, within this time
    "follow_tolerance_percent": F("float", minimum=0.1, maximum=10.0, required=False, default=1.0,
                                  doc="STAT's applied duty may differ this much from the commanded duty",
                                  why="the duty's quantisation and a slew step are well below 1 %; 10 % is a fault"),
    "follow_time_s": F("float", minimum=0.1, maximum=2.0, required=False, default=0.3,
                       doc="for at most this long (then the controller is faulty and the rig trips)",
                       why="a few STAT periods; past 2 s a runaway motor gains hundreds of rpm"),
    "motor": _motor,
}, required=False, doc="PWM speed controller (Section 5.4.3)")

TACH_SCHEMA = S({
    "url": F("str", check=_url_check("tach")),
    "magnets_per_rev": F("int", minimum=1, maximum=12, required=False, default=3, doc="Section 5.6: three magnets",
                         why="magnets on the propeller adapter: 1 to 12"),
    "average_revs": F("int", minimum=1, maximum=50, required=False, default=4, doc="whole revolutions averaged",
                      why="beyond 50 revolutions (1.5 s at 2000 rpm) the reading lags the speed loop"),
    "tolerance_fraction": F("float", positive=True, maximum=0.9, required=False, default=0.35,
                            doc="accepted pulse interval (1 +- tol) x expected",
                            why="below 1: a pulse at the next magnet's time must be rejected"),
    "loss_periods": F("float", minimum=1.5, maximum=100.0, required=False, default=4.0,
                      why="missing pulses before the tach counts as lost: more than one period, at most 100"),
    "min_rpm": F("float", minimum=10.0, maximum=1000.0, required=False, default=150.0,
                 why="the lowest speed the magnetic pickup resolves (Section 5.6: 150 rpm)"),
    "max_rpm": F("float", minimum=1000.0, maximum=30000.0, required=False, default=9000.0,
                 doc="sensor limit, Section 5.6", why="magnetic pickups: 9000 rpm here (Section 5.6), 30000 at most"),
    "timeout_s": F("float", required=False, default=0.5, **_TIMEOUT),
    "baud": F("int", required=False, default=115200, **_BAUD),
}, required=False, doc="magnetic tachometer (Section 5.6)")

_node = S({
    "node_id": F("int", minimum=1, maximum=63, why="node ids of the accelerometer CAN protocol (docs/protocols.md)"),
    "position_m": F("float", minimum=-2.0, maximum=5.0, doc="distance ahead of the pivot along the pylon axis",
                    why="on the pylon or the nacelle of a rig at most full-scale; thesis 0.11 and 0.22 m"),
    "sensitivity_lsb_per_g": F("float", minimum=1.0, maximum=1e6, required=False, default=8192.0,
                               why="MEMS accelerometers: 16384 LSB/g at +-2 g to 2048 at +-16 g"),
    "offset_lsb": F("float_list", minimum=-32768.0, maximum=32767.0, required=False, default=[0.0, 0.0, 0.0],
                    check=_three, why="a 16-bit sample"),
    "axis_signs": F("float_list", minimum=-1.0, maximum=1.0, required=False, default=[1.0, 1.0, 1.0], check=_signs,
                    why="each axis as mounted (1) or reversed (-1)"),
}, doc="one accelerometer node")

ACCEL_SCHEMA = S({
    "url": F("str", check=_url_check("accel"), doc="sim://, can://socketcan/can0, can://virtual/rig"),
    "sample_rate_hz": F("float", minimum=1.0, maximum=4000.0, required=False, default=500.0,
                        why="the nodes' output data rate: up to 4 kHz"),
    "pitch_axis": F("enum", choices=("x", "y", "z"), required=False, default="z", doc="sensor axis along the vertical"),
    "yaw_axis": F("enum", choices=("x", "y", "z"), required=False, default="y", doc="sensor axis along the lateral"),
    "fit": F("enum", choices=("rotation_translation", "rotation"), required=False, default="rotation_translation"),
    "gravity_m_s2": F("float", minimum=9.7, maximum=9.9, required=False, default=9.81,
                      why="Earth's surface gravity: 9.78 (equator) to 9.83 (poles)"),
    "time_frame_every": F("int", minimum=1, maximum=65535, required=False, default=100,
                          why="a 16-bit frame counter (docs/protocols.md)"),
    "timeout_s": F("float", required=False, default=0.5, **_TIMEOUT),
    "bitrate": F("int", minimum=10_000, maximum=8_000_000, required=False, default=500000,
                 why="CAN: 10 kbit/s to 1 Mbit/s (CAN FD data phase: 8 Mbit/s)"),
    "nodes": ListOf(_node, min_items=1, required=False,
                    doc="accelerometer nodes on the motor support; default: two at 0.8 L and L + L_motor"),
}, required=False, doc="accelerometers on the motor support (CAN)")

TUNNEL_SCHEMA = S({
    "url": F("str", check=_url_check("tunnel"), doc="sim://, serial://..., manual://"),
    "pitot_url": F("str", required=False, nullable=True, check=_url_check("tunnel"),
                   doc="manual:// only: where the pitot is read (sim:// or serial://); null: ask the operator"),
    "pitot_coefficient": F("float", minimum=0.5, maximum=2.0, required=False, default=1.0,
                           why="a pitot-static probe's calibration factor is within a few % of 1"),
    "ambient_pressure_Pa": F("float", minimum=5e4, maximum=1.2e5, required=False, default=101325.0,
                             why="laboratory air from 5500 m altitude (500 hPa) to 1200 hPa"),
    "ambient_temperature_K": F("float", minimum=230.0, maximum=330.0, required=False, default=288.15,
                               why="laboratory air: -43 to +57 degC"),
    "min_speed_m_s": F("float", nonneg=True, maximum=100.0, required=False, default=2.0, doc="Table 5.1",
                       why="the tunnel's lowest steady speed (Table 5.1: 2 m/s)"),
    "max_speed_m_s": F("float", positive=True, maximum=300.0, required=False, default=40.0, doc="Table 5.1, open loop",
                       why="subsonic tunnels; Table 5.1: 40 m/s"),
    "settle_tolerance_m_s": F("float", minimum=0.01, maximum=5.0, required=False, default=0.1,
                              why="the pitot resolves a few mm/s at 10 m/s; 5 m/s is no settling at all"),
    "settle_hold_s": F("float", minimum=0.1, maximum=600.0, required=False, default=3.0,
                       why="time inside the tolerance before the speed counts as settled"),
    "settle_timeout_s": F("float", minimum=1.0, maximum=3600.0, required=False, default=180.0,
                          why="a tunnel settles within minutes (time constant about 4 s)"),
    "sample_period_s": F("float", minimum=0.001, maximum=10.0, required=False, default=0.1,
                         why="the pitot's sampling: 1 kHz to one reading per 10 s"),
    "timeout_s": F("float", required=False, default=0.2, **_TIMEOUT),
    "retries": F("int", required=False, default=2, **_RETRIES),
    "baud": F("int", required=False, default=115200, **_BAUD),
}, required=False, doc="wind tunnel (Section 5.1)")

DEVICE_SCHEMAS = {"pwm": PWM_SCHEMA, "tach": TACH_SCHEMA, "accel": ACCEL_SCHEMA, "tunnel": TUNNEL_SCHEMA}

DEVICES_SCHEMA = S(dict(DEVICE_SCHEMAS), required=False, doc="device backends by URL and their calibration (drivers/)")

_SCALE = dict(minimum=0.01, maximum=100.0, why="a truth within a factor 100 of the nominal model")

SIM_SCHEMA = S({
    "seed": F("int", nonneg=True, maximum=2**32 - 1, required=False, default=0, why="numpy's 32-bit seed range"),
    "model": F("enum", choices=("auto", "prediction", "standin"), required=False, default="auto",
               doc="whirl model of the twin: prediction = predictions.model.build_model, "
                   "auto = that or the 2-DOF stand-in if it cannot be built"),
    "flexible_blades": F("bool", required=False, default=False),
    "stiffness_scale": F("float", required=False, default=1.0,
                         doc="true pylon stiffness / nominal (an unknown truth for the analysis)", **_SCALE),
    "damping_scale": F("float", nonneg=True, maximum=100.0, required=False, default=1.0,
                       doc="true pylon damping / nominal", why="0 (undamped) to 100 x the nominal damping"),
    # the twin's truth beyond the two scales (drivers/sim/twin.py true_rig): owned by the beam model's engineer
    "truth": S({
        "pylon_model": F("enum", choices=("as_rig", "torsion_spring", "beam"), required=False, default="as_rig",
                         doc="structural model of the truth (as_rig: the rig file's pylon.model)"),
        "clamp_stiffness_scale": F("float", minimum=0.05, maximum=20.0, required=False, default=1.0,
                                   doc="beam: true / nominal clamp stiffness 1 / clamp_compliance_rad_N_m",
                                    why="a clamp 20 x softer or stiffer than estimated"),
        "tip_inertia_scale": F("float", minimum=0.2, maximum=5.0, required=False, default=1.0,
                               doc="beam: true / nominal transverse inertias of the tip bodies",
                                why="estimated inertias wrong by up to a factor 5"),
        "spin_inertia_scale": F("float", minimum=0.0, maximum=10.0, required=False, default=1.0,
                                doc="beam: true / nominal spin inertias of the tip bodies",
                                 why="0 (no spinning armature) to 10 x the estimate"),
        "unsteady_lift": F("enum", choices=("as_rig", "quasi_steady", "theodorsen"), required=False,
                           default="as_rig", doc="blade-section lift of the truth (rigid blades)"),
    }, required=False, doc="the twin's truth, independent of the model the prediction uses"),
    "tap_duration_s": F("float", minimum=0.0, maximum=0.2, required=False, default=0.01,
                        doc="contact time of a tap (half-sine), s; 0: an ideal impulse",
                         why="a hammer or finger tap: milliseconds; 0.2 s is a push, not a tap"),
    "motor": S({
        "torque_scale": F("float", required=False, default=1.0, doc="true propeller torque / Table D.2", **_SCALE),
        "current_limit_A": F("float", minimum=0.1, maximum=200.0, required=False, default=30.0, doc="Table 5.4",
                             why="the controller's current limit (Table 5.4: 30 A)"),
    }, required=False),
    "tunnel": S({
        "time_constant_s": F("float", minimum=0.01, maximum=600.0, required=False, default=4.0,
                             why="the tunnel's speed response: seconds to minutes"),
        "turbulence_intensity": F("float", nonneg=True, maximum=0.2, required=False, default=0.0015, doc="Table 5.1",
                                  unit="fraction", why="Table 5.1: 0.15 %; 20 % is a gusty atmosphere"),
        "turbulence_time_scale_s": F("float", minimum=1e-4, maximum=10.0, required=False, default=0.05,
                                     why="integral time scale of the test-section turbulence"),
        "gust_scale": F("float", nonneg=True, maximum=100.0, required=False, default=1.0,
                        doc="gust moments / (model aerodynamic stiffness x gust angle)",
                        why="0 (no gust load) to 100 x the quasi-steady gust moment"),
        "dp_noise_Pa": F("float", nonneg=True, maximum=100.0, required=False, default=0.05,
                         why="pressure-sensor noise; 100 Pa is the dynamic pressure at 13 m/s"),
        "dp_rate_hz": F("float", minimum=0.1, maximum=1000.0, required=False, default=20.0,
                        why="the pressure sensor's output rate"),
    }, required=False),
    "tach": S({
        "spacing_error_deg": F("float_list", minimum=-30.0, maximum=30.0, required=False, default=[0.0, 1.5, -1.0],
                               check=_spacing, doc="angular error of each magnet (one per magnet)",
                               why="magnets glued by hand: a few degrees; 30 deg is a quarter of the 120 deg spacing"),
        "jitter_s": F("float", nonneg=True, maximum=0.01, required=False, default=20e-6,
                      doc="timing jitter of a pulse (1 sigma)", why="a pickup's jitter: microseconds; 10 ms is 1/3 rev"),
        "glitch_rate_hz": F("float", nonneg=True, maximum=1000.0, required=False, default=0.0, doc="spurious pulses",
                            why="0 to more spurious pulses than real ones at 2000 rpm (100 Hz)"),
    }, required=False),
    "accel": S({
        "noise_m_s2": F("float", nonneg=True, maximum=10.0, required=False, default=0.005,
                        doc="white noise per axis (1 sigma)", why="MEMS noise: mm/s2; 10 m/s2 is 1 g"),
        "vibration_1p_m_s2": F("float", nonneg=True, maximum=100.0, required=False, default=0.02,
                               doc="1P (imbalance) at 2000 rpm", why="0 to 10 g of rotor imbalance"),
        "vibration_3p_m_s2": F("float", nonneg=True, maximum=100.0, required=False, default=0.01,
                               doc="3P (blade passage) at 2000 rpm", why="0 to 10 g of blade passage"),
        "clock_ppm": F("float", minimum=-500.0, maximum=500.0, required=False, default=0.0,
                       doc="sample clock error of the nodes", why="crystal and RC oscillators: within +-500 ppm"),
    }, required=False),
    "whirl": S({
        "amplitude_limit_rad": F("float", positive=True, maximum=1.0, required=False, nullable=True, default=0.05,
                                 doc="soft amplitude limit; null: linear, unbounded",
                                 why="the pylon's stop: at most 1 rad (57 deg)"),
        "grid_speed_step_m_s": F("float", minimum=0.01, maximum=10.0, required=False, default=0.5,
                                 why="speed grid of the twin's cached matrices"),
        "grid_rpm_step": F("float", minimum=1.0, maximum=2000.0, required=False, default=100.0, unit="rpm",
                           why="rpm grid of the twin's cached matrices"),
        "aero_min_rpm": F("float", nonneg=True, maximum=5000.0, required=False, default=300.0,
                          why="below this the twin drops the rotor's aerodynamics"),
    }, required=False),
}, required=False, doc="digital-twin options (drivers/sim)")


def _prefill(schema, data):
    if not isinstance(schema, Section):
        return data
    data = dict(data or {})
    for key, sub in schema.fields.items():
        if isinstance(sub, Section) and not sub.required:
            if data.get(key) is None:
                data[key] = {}
            data[key] = _prefill(sub, data[key])
    return data


def _plain(x: Any) -> Any:
    if isinstance(x, Frozen):
        return x.to_dict()
    if isinstance(x, Mapping):
        return {k: _plain(v) for k, v in x.items()}
    return x


def settings(schema: Section, value: Any, where: str = "<defaults>") -> Frozen:
    """``value`` (a validated section, a mapping or None) with every default filled in."""
    return freeze(validate(schema, _prefill(schema, _plain(value)), where))


def default_nodes(rig) -> list[dict]:
    """Two sensors on the motor support when the rig file names none: one over the pylon's
    end (0.8 L) and one at the motor's front (L + L_motor), distances from the pivot [m]."""
    L = float(rig.pylon.length_m)
    Lm = float(rig.motor.length_m) if rig.get("motor") is not None else 0.0
    return [{"node_id": 1, "position_m": round(0.8 * L, 6)},
            {"node_id": 2, "position_m": round(L + max(Lm, 0.2 * L), 6)}]


def device_settings(rig, kind: str) -> Frozen:
    """The rig's ``devices.<kind>`` with every default filled in (a missing device: ``sim://``;
    missing accelerometer nodes: :func:`default_nodes`)."""
    src = rig.get("_source", "<rig>")
    dev = rig.get("devices")
    sec = dev.get(kind) if dev is not None else None
    data = _plain(sec) if sec is not None else {"url": "sim://"}
    if kind == "accel" and not data.get("nodes"):
        data = dict(data, nodes=default_nodes(rig))
    return settings(DEVICE_SCHEMAS[kind], data, f"{src}: devices.{kind}")
