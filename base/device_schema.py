"""Schemas of the rig file's ``devices:`` and ``sim:`` sections (imported by ``rig/config.py``).

Both sections are optional (a rig used only for predictions, such as
``gaudemaris_test_case.yaml``, has neither). Inside them, every key has a
default except the device URLs and the accelerometer nodes. :func:`settings`
returns a section with all defaults filled in, also for missing sub-sections.
"""

from __future__ import annotations

from typing import Any, Mapping

from .schema import Field, Frozen, ListOf, Section, freeze, validate

__all__ = ["DEVICES_SCHEMA", "SIM_SCHEMA", "DEVICE_SCHEMAS", "settings", "device_settings", "default_nodes",
           "KNOWN_SCHEMES"]

F, S = Field, Section

#: schemes each device kind accepts (kept in step with drivers/registry.py)
KNOWN_SCHEMES = {
    "pwm": ("sim", "serial"),
    "tach": ("sim", "serial"),
    "accel": ("sim", "can"),
    "tunnel": ("sim", "serial", "manual"),
}


def _url_check(kind: str):
    def check(v: str) -> str | None:
        if "://" not in v:
            return f"a device URL scheme://... for {kind}, scheme one of {', '.join(KNOWN_SCHEMES[kind])}"
        scheme = v.split("://", 1)[0].lower()
        if scheme not in KNOWN_SCHEMES[kind]:
            return (f"a device URL whose scheme is one of {', '.join(KNOWN_SCHEMES[kind])} for {kind} "
                    f"(e.g. sim://, serial:///dev/ttyACM0?baud=115200, can://socketcan/can0)")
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


_motor = S({
    "back_emf_V_s_rad": F("float", positive=True, required=False, default=0.0382,
                          doc="k_e = k_t; 0.0382 gives 6000 rpm no-load at 24 V (Table 5.2)"),
    "resistance_ohm": F("float", positive=True, required=False, default=0.6, doc="armature resistance"),
    "rotor_inertia_kg_m2": F("float", positive=True, required=False, default=5.0e-5,
                             doc="motor rotor, propeller adapter and magnet support"),
    "propeller_inertia_kg_m2": F("float", positive=True, required=False, default=880.01e-6, doc="J1, eq. 3.50"),
    "friction_Nm": F("float", nonneg=True, required=False, default=0.005),
    "viscous_Nm_s_rad": F("float", nonneg=True, required=False, default=1.0e-5),
}, required=False, doc="DC motor constants (feed-forward map and the twin)")

PWM_SCHEMA = S({
    "url": F("str", check=_url_check("pwm"), doc="sim:// or serial:///dev/ttyACM0?baud=115200"),
    "supply_V": F("float", positive=True, maximum=48.0, required=False, default=24.0, doc="Table 5.4: 12-48 V"),
    "max_duty_percent": F("float", positive=True, maximum=100.0, required=False, default=90.0),
    "slew_limit_percent_s": F("float", positive=True, required=False, default=20.0, doc="driver-side duty ramp"),
    "heartbeat_period_s": F("float", positive=True, required=False, default=0.2),
    "heartbeat_timeout_s": F("float", minimum=0.05, maximum=10.0, required=False, default=1.0,
                             doc="controller drops the PWM to 0 after this host silence"),
    "status_period_s": F("float", positive=True, required=False, default=0.1),
    "timeout_s": F("float", positive=True, required=False, default=0.05, doc="per request attempt"),
    "retries": F("int", nonneg=True, maximum=10, required=False, default=3),
    # the read-back check (drivers/pwm.py): STAT's applied duty within this of the command, within this time
    "follow_tolerance_percent": F("float", minimum=0.1, maximum=10.0, required=False, default=1.0,
                                  doc="STAT's applied duty may differ this much from the commanded duty"),
    "follow_time_s": F("float", minimum=0.1, maximum=2.0, required=False, default=0.3,
                       doc="for at most this long (then the controller is faulty and the rig trips)"),
    "motor": _motor,
}, required=False, doc="PWM speed controller (Section 5.4.3)")

TACH_SCHEMA = S({
    "url": F("str", check=_url_check("tach")),
    "magnets_per_rev": F("int", minimum=1, maximum=12, required=False, default=3, doc="Section 5.6: three magnets"),
    "average_revs": F("int", minimum=1, maximum=50, required=False, default=4, doc="whole revolutions averaged"),
    "tolerance_fraction": F("float", positive=True, maximum=0.9, required=False, default=0.35,
                            doc="accepted pulse interval (1 +- tol) x expected"),
    "loss_periods": F("float", minimum=1.5, required=False, default=4.0),
    "min_rpm": F("float", positive=True, required=False, default=150.0),
    "max_rpm": F("float", positive=True, required=False, default=9000.0, doc="sensor limit, Section 5.6"),
    "timeout_s": F("float", positive=True, required=False, default=0.5),
    "baud": F("int", positive=True, required=False, default=115200),
}, required=False, doc="magnetic tachometer (Section 5.6)")

_node = S({
    "node_id": F("int", minimum=1, maximum=63),
    "position_m": F("float", doc="distance ahead of the pivot along the pylon axis"),
    "sensitivity_lsb_per_g": F("float", positive=True, required=False, default=8192.0),
    "offset_lsb": F("float_list", required=False, default=[0.0, 0.0, 0.0], check=_three),
    "axis_signs": F("float_list", required=False, default=[1.0, 1.0, 1.0], check=_signs),
}, doc="one accelerometer node")

ACCEL_SCHEMA = S({
    "url": F("str", check=_url_check("accel"), doc="sim://, can://socketcan/can0, can://virtual/rig"),
    "sample_rate_hz": F("float", positive=True, maximum=4000.0, required=False, default=500.0),
    "pitch_axis": F("enum", choices=("x", "y", "z"), required=False, default="z", doc="sensor axis along the vertical"),
    "yaw_axis": F("enum", choices=("x", "y", "z"), required=False, default="y", doc="sensor axis along the lateral"),
    "fit": F("enum", choices=("rotation_translation", "rotation"), required=False, default="rotation_translation"),
    "gravity_m_s2": F("float", positive=True, required=False, default=9.81),
    "time_frame_every": F("int", minimum=1, maximum=65535, required=False, default=100),
    "timeout_s": F("float", positive=True, required=False, default=0.5),
    "bitrate": F("int", positive=True, required=False, default=500000),
    "nodes": ListOf(_node, min_items=1, required=False,
                    doc="accelerometer nodes on the motor support; default: two at 0.8 L and L + L_motor"),
}, required=False, doc="accelerometers on the motor support (CAN)")

TUNNEL_SCHEMA = S({
    "url": F("str", check=_url_check("tunnel"), doc="sim://, serial://..., manual://"),
    "pitot_url": F("str", required=False, nullable=True, check=_url_check("tunnel"),
                   doc="manual:// only: where the pitot is read (sim:// or serial://); null: ask the operator"),
    "pitot_coefficient": F("float", positive=True, required=False, default=1.0),
    "ambient_pressure_Pa": F("float", positive=True, required=False, default=101325.0),
    "ambient_temperature_K": F("float", positive=True, required=False, default=288.15),
    "min_speed_m_s": F("float", nonneg=True, required=False, default=2.0, doc="Table 5.1"),
    "max_speed_m_s": F("float", positive=True, required=False, default=40.0, doc="Table 5.1, open loop"),
    "settle_tolerance_m_s": F("float", positive=True, required=False, default=0.1),
    "settle_hold_s": F("float", positive=True, required=False, default=3.0),
    "settle_timeout_s": F("float", positive=True, required=False, default=180.0),
    "sample_period_s": F("float", positive=True, required=False, default=0.1),
    "timeout_s": F("float", positive=True, required=False, default=0.2),
    "retries": F("int", nonneg=True, maximum=10, required=False, default=2),
    "baud": F("int", positive=True, required=False, default=115200),
}, required=False, doc="wind tunnel (Section 5.1)")

DEVICE_SCHEMAS = {"pwm": PWM_SCHEMA, "tach": TACH_SCHEMA, "accel": ACCEL_SCHEMA, "tunnel": TUNNEL_SCHEMA}

DEVICES_SCHEMA = S(dict(DEVICE_SCHEMAS), required=False, doc="device backends by URL and their calibration (drivers/)")

SIM_SCHEMA = S({
    "seed": F("int", nonneg=True, required=False, default=0),
    "model": F("enum", choices=("auto", "prediction", "standin"), required=False, default="auto",
               doc="whirl model of the twin: prediction = predictions.model.build_model, "
                   "auto = that or the 2-DOF stand-in if it cannot be built"),
    "flexible_blades": F("bool", required=False, default=False),
    "stiffness_scale": F("float", positive=True, required=False, default=1.0,
                         doc="true pylon stiffness / nominal (an unknown truth for the analysis)"),
    "damping_scale": F("float", nonneg=True, required=False, default=1.0, doc="true pylon damping / nominal"),
    "motor": S({
        "torque_scale": F("float", positive=True, required=False, default=1.0, doc="true propeller torque / Table D.2"),
        "current_limit_A": F("float", positive=True, required=False, default=30.0, doc="Table 5.4"),
    }, required=False),
    "tunnel": S({
        "time_constant_s": F("float", positive=True, required=False, default=4.0),
        "turbulence_intensity": F("float", nonneg=True, maximum=0.2, required=False, default=0.0015, doc="Table 5.1"),
        "turbulence_time_scale_s": F("float", positive=True, required=False, default=0.05),
        "gust_scale": F("float", nonneg=True, required=False, default=1.0,
                        doc="gust moments / (model aerodynamic stiffness x gust angle)"),
        "dp_noise_Pa": F("float", nonneg=True, required=False, default=0.05),
        "dp_rate_hz": F("float", positive=True, required=False, default=20.0),
    }, required=False),
    "tach": S({
        "spacing_error_deg": F("float_list", required=False, default=[0.0, 1.5, -1.0], check=_spacing,
                               doc="angular error of each magnet (one per magnet)"),
        "jitter_s": F("float", nonneg=True, required=False, default=20e-6, doc="timing jitter of a pulse (1 sigma)"),
        "glitch_rate_hz": F("float", nonneg=True, required=False, default=0.0, doc="spurious pulses"),
    }, required=False),
    "accel": S({
        "noise_m_s2": F("float", nonneg=True, required=False, default=0.005, doc="white noise per axis (1 sigma)"),
        "vibration_1p_m_s2": F("float", nonneg=True, required=False, default=0.02, doc="1P (imbalance) at 2000 rpm"),
        "vibration_3p_m_s2": F("float", nonneg=True, required=False, default=0.01, doc="3P (blade passage) at 2000 rpm"),
        "clock_ppm": F("float", minimum=-500.0, maximum=500.0, required=False, default=0.0,
                       doc="sample clock error of the nodes"),
    }, required=False),
    "whirl": S({
        "amplitude_limit_rad": F("float", positive=True, required=False, nullable=True, default=0.05,
                                 doc="soft amplitude limit; null: linear, unbounded"),
        "grid_speed_step_m_s": F("float", positive=True, required=False, default=0.5),
        "grid_rpm_step": F("float", positive=True, required=False, default=100.0),
        "aero_min_rpm": F("float", nonneg=True, required=False, default=300.0),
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
