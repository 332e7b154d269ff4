"""Model updating from a ground test (``whirl calibrate``'s pipeline, for notebooks and the campaign too).

A ground test is recorded with the tunnel off: the rotor still (the pitch and
yaw modes), then a rotor-speed sweep at zero wind (the backward and forward
whirl modes split by the gyroscopic coupling, thesis eq. 3.37). Each of its
acquisition windows (one per rotor speed) is identified from the raw pitch and
yaw accelerations (:func:`whirlrig.analysis.identify.identify`); the model's
pylon stiffness ``K_theta, K_psi`` and damping ``C_theta, C_psi`` (eq. 3.35-3.36)
are then fitted by least squares to the identified frequencies and damping
ratios (:func:`whirlrig.analysis.calibrate.calibrate_pylon`), the calibrated rig
file is written, and the flutter speed is predicted with the nominal and the
calibrated pylon. :func:`calibrate` returns a typed :class:`Calibration`.

The model callback
    At zero wind and rotor speed Omega the model's second-order matrices
    ``M, C(Omega), K(Omega), Ca, Ka`` (with the propeller's aerodynamics at V = 0
    when it turns; none when it is still) are computed once per rotor speed;
    a trial pylon only changes the pitch and yaw diagonal entries of C and K,
    where the pylon's springs and dampers sit in both the rigid-blade and the
    flexible-blade model (``C = diag(C_theta, C_psi) + G``, ``K = diag(K_theta, K_psi)``
    on the pylon coordinates). The two pylon modes are the eigenvalues with the
    largest pylon share of the kinetic energy, tagged backward/forward by the
    whirl phase (as :func:`whirlrig.predictions.predict.predict` does).

Symmetric pylon
    A round tube has ``K_theta = K_psi``: its pitch and yaw modes coincide with
    the rotor still, and the frequencies of the sweep depend on the two
    stiffnesses only through symmetric functions, so their difference is not
    identifiable near the symmetric point. When the nominal rig has equal pitch
    and yaw figures, one stiffness and one damping are fitted for both
    (``--separate`` fits four).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..analysis.compare import pick_mode
from ..base.errors import ConfigError, ModelError, RigError
from ..base.schema import plain_data
from .offline import PredictedPoint, band_from_predictions, clean_json, identify_step, pylon_modes
from .recorded import Recording
from .recording import ROTOR_STILL_RPM, TUNNEL_OFF_M_S

__all__ = ["PYLON_KEYS", "PylonModel", "Calibration", "ground_test_points", "calibrate", "calibrated_yaml_text",
           "write_calibrated_rig"]

#: The rig file's pylon keys the calibration sets.
PYLON_KEYS = ("stiffness_pitch_Nm_rad", "stiffness_yaw_Nm_rad", "damping_pitch_N_m_s_rad", "damping_yaw_N_m_s_rad")
_SYMMETRIC = {"stiffness_Nm_rad": ("stiffness_pitch_Nm_rad", "stiffness_yaw_Nm_rad"),
              "damping_N_m_s_rad": ("damping_pitch_N_m_s_rad", "damping_yaw_N_m_s_rad")}


def nominal_pylon(rig) -> dict:
    """The pylon's K_theta, K_psi [N.m/rad] and C_theta, C_psi [N.m.s/rad] of the rig (``pylon_figures``)."""
    from ..predictions.pylon import pylon_figures

    py = pylon_figures(rig.pylon)
    return {"stiffness_pitch_Nm_rad": float(py.stiffness_pitch_Nm_rad),
            "stiffness_yaw_Nm_rad": float(py.stiffness_yaw_Nm_rad),
            "damping_pitch_N_m_s_rad": float(py.damping_pitch_N_m_s_rad),
            "damping_yaw_N_m_s_rad": float(py.damping_yaw_N_m_s_rad)}


def expand_params(params: dict) -> dict:
    """Symmetric parameter names (``stiffness_Nm_rad``, ``damping_N_m_s_rad``) to the four rig keys."""
    out = {}
    for k, v in params.items():
        for key in _SYMMETRIC.get(k, (k,)):
            out[key] = float(v)
    return out


class PylonModel:
    """``model_fn(params, rpm)`` of :func:`whirlrig.analysis.calibrate.calibrate_pylon` for a whirl model.

    Parameters
    ----------
    model : the rig's model (``build_model``), with ``matrices(v, omega, aero=...)`` or ``state_space``
    nominal : dict
        The pylon figures the model was built with (:func:`nominal_pylon`).

    Calling it with a parameter dict (rig keys, or the symmetric names) and a rotor speed [rpm]
    returns the two pylon modes at zero wind (:class:`~whirlrig.rig.offline.PredictedPoint`).
    """

    def __init__(self, model, nominal: dict):
        self.model = model
        self.nominal = dict(nominal)
        self._cache: dict = {}
        self.fallbacks: list = []

    def system(self, rpm: float):
        """Second-order matrices at V = 0 and ``rpm`` (cached per 0.1 rpm)."""
        from ..predictions.model import rpm_to_rad_s

        key = round(float(rpm), 1)
        got = self._cache.get(key)
        if got is not None:
            return got
        still = rpm < ROTOR_STILL_RPM
        omega = rpm_to_rad_s(max(rpm, 0.0))

        def mats(aero: bool):
            if hasattr(self.model, "matrices"):
                return self.model.matrices(0.0, omega, aero=aero)
            return self.model.state_space(0.0, omega, aero=aero).system

        if still:
            sys = mats(False)
        else:
            try:
                sys = mats(True)
                if not all(np.all(np.isfinite(x)) for x in (sys.Ca, sys.Ka)):
                    raise ModelError("aerodynamic matrices not finite")
            except (ModelError, ValueError, ArithmeticError, np.linalg.LinAlgError) as err:
                self.fallbacks.append(f"{rpm:.0f} rpm: no aerodynamics at zero wind ({err}); structure only")
                sys = mats(False)
        self._cache[key] = (sys, omega, still)
        return self._cache[key]

    def __call__(self, params: dict, rpm: float) -> list[PredictedPoint]:
        from ..predictions.eigen import SecondOrder, StateSpace, state_matrix

        p = dict(self.nominal)
        p.update(expand_params(params))
        sys, omega, still = self.system(rpm)
        ti, pi = int(self.model.theta_index), int(self.model.psi_index)
        K, C = np.array(sys.K, float), np.array(sys.C, float)
        K[ti, ti] += p["stiffness_pitch_Nm_rad"] - self.nominal["stiffness_pitch_Nm_rad"]
        K[pi, pi] += p["stiffness_yaw_Nm_rad"] - self.nominal["stiffness_yaw_Nm_rad"]
        C[ti, ti] += p["damping_pitch_N_m_s_rad"] - self.nominal["damping_pitch_N_m_s_rad"]
        C[pi, pi] += p["damping_yaw_N_m_s_rad"] - self.nominal["damping_yaw_N_m_s_rad"]
        s2 = SecondOrder(sys.M, C, K, sys.Ca, sys.Ka)
        return pylon_modes(StateSpace(state_matrix(s2), s2.n_dof, ti, pi, 0.0, omega, s2), still)

    def curves(self, params: dict, rpm_grid: Sequence[float]) -> dict:
        return mode_curves(self, params, rpm_grid)


def mode_curves(model_fn, params: dict, rpm_grid: Sequence[float]) -> dict:
    """Frequencies and damping ratios of the two pylon modes of ``model_fn`` over ``rpm_grid`` (lower first)."""
    f, z = [], []
    for r in rpm_grid:
        modes = sorted(model_fn(params, float(r)), key=lambda m: m.frequency_hz)
        modes = (modes + [modes[-1]])[:2] if modes else []
        f.append([m.frequency_hz for m in modes] or [np.nan, np.nan])
        z.append([m.damping_ratio for m in modes] or [np.nan, np.nan])
    return {"rpm": [float(r) for r in rpm_grid], "frequency_hz": np.array(f), "damping_ratio": np.array(z)}


# ============================================================================ the ground test

def ground_test_points(steps, model_fn: PylonModel, x0: dict, *, method: str = "auto", band_hz=None,
                       rotation: str = "ccw_from_front", max_frequency_diff_rel: float = 0.3):
    """Identify each ground-test window and keep the pylon modes.

    For every window with the tunnel off (measured speed below 1 m/s; the last window of a held
    step), the modes are identified and, for each of the two modes the nominal model predicts at
    that rotor speed, the identified mode nearest in frequency (within ``max_frequency_diff_rel``)
    is kept: spurious poles of the identification stay out of the fit. With the rotor still the
    two predicted modes of a round pylon coincide and one identified mode is kept.

    Returns
    -------
    points : list of GroundTestPoint
    identified : list of (StepRecord, IdentificationResult or None, error str)
    notes : list of str
    """
    from ..analysis.calibrate import GroundTestPoint

    from .progress import tracked

    points, identified, notes = [], [], []
    for rec in tracked(steps, "whirl calibrate: identifying steps"):
        if rec.held:
            continue
        if rec.v_m_s >= TUNNEL_OFF_M_S:
            notes.append(f"step {rec.step_index + 1}: tunnel at {rec.v_m_s:.2f} m/s: not a ground-test point, left out")
            continue
        ident, err = identify_step(rec, method=method, band_hz=band_hz, rotation=rotation)
        identified.append((rec, ident, err))
        if ident is None or not ident.modes:
            notes.append(f"step {rec.step_index + 1} ({rec.rpm:.0f} rpm): {err or 'no mode identified'}")
            continue
        chosen = []
        free = ident.excitation == "free_decay"
        for p in model_fn(x0, rec.rpm):
            cands = [m for m in ident.modes if m not in chosen
                     and abs(m.frequency_hz - p.frequency_hz) <= max_frequency_diff_rel * p.frequency_hz]
            if p.name in ("backward", "forward"):
                cands = [m for m in cands if m.whirl == p.name] or cands
            m = pick_mode(cands, p.frequency_hz, free, window_rel=max_frequency_diff_rel)
            if m is not None:
                chosen.append(m)
        left = len(ident.modes) - len(chosen)
        if left:
            notes.append(f"step {rec.step_index + 1} ({rec.rpm:.0f} rpm): {left} identified pole(s) away from the "
                         f"model's pylon modes left out")
        if chosen:
            points.append(GroundTestPoint(float(rec.rpm), tuple(sorted(chosen, key=lambda m: m.frequency_hz))))
    return points, identified, notes


@dataclass
class Calibration:
    """What ``whirl calibrate`` found (see :func:`calibrate_recording`)."""

    recording: str
    rig_source: str
    output: str
    model_name: str
    symmetric: bool
    points: list
    identified: list
    nominal: dict                 # the four rig keys, nominal
    fitted: dict                  # the four rig keys, fitted
    fitted_std: dict
    result: Any                   # analysis.calibrate.CalibrationResult (its params in the fitted names)
    result_before: tuple          # model modes at each point with the nominal pylon
    v_crit_rpm: float = 0.0
    v_crit_before: float | None = None
    v_crit_after: float | None = None
    mode_before: str | None = None
    mode_after: str | None = None
    curves_before: dict = field(default_factory=dict)
    curves_after: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)
    rig_values: dict | None = None             # the pylon keys written (default: ``fitted``)
    v_crit_std: float | None = None            # one sigma: the fit's covariance and v_crit_model_form, in quadrature
    v_crit_model_form: dict = field(default_factory=dict)    # named one-sigma model-form terms [m/s]
    v_crit_interval: tuple | None = None       # 90 %

    def to_json(self) -> dict:
        def modes(ms):
            return [{"whirl": getattr(m, "whirl", None), "frequency_hz": m.frequency_hz,
                     "damping_ratio": m.damping_ratio,
                     "frequency_std_hz": getattr(m, "frequency_std_hz", None),
                     "damping_ratio_std": getattr(m, "damping_ratio_std", None)} for m in ms]

        return clean_json({
            "recording": self.recording, "rig_source": self.rig_source, "output": self.output,
            "model": self.model_name, "symmetric": self.symmetric,
            "points": [{"rpm": p.rpm, "measured": modes(p.modes), "nominal_model": modes(b),
                        "calibrated_model": modes(a)}
                       for p, b, a in zip(self.points, self.result_before, self.result.predicted)],
            "nominal": self.nominal, "fitted": self.fitted, "fitted_std": self.fitted_std,
            "ratio": {k: self.fitted[k] / self.nominal[k] if self.nominal[k] else None for k in self.fitted},
            "fit": {"success": self.result.success, "cost": self.result.cost,
                    "reduced_chi2": self.result.reduced_chi2, "nfev": self.result.nfev,
                    "message": self.result.message, "residuals": list(self.result.residuals)},
            "v_crit": {"rpm": self.v_crit_rpm, "nominal_m_s": self.v_crit_before, "calibrated_m_s": self.v_crit_after,
                       "nominal_mode": self.mode_before, "calibrated_mode": self.mode_after,
                       "calibrated_std_m_s": self.v_crit_std, "calibrated_model_form_m_s": self.v_crit_model_form,
                       "calibrated_interval_90_m_s": list(self.v_crit_interval) if self.v_crit_interval else None,
                       "updated_from_measurements": True},
            "notes": list(self.notes),
        })


def _v_crit(model, rpm: float, grid: np.ndarray):
    from ..predictions.model import rpm_to_rad_s
    from ..predictions.predict import predict

    p = predict(model, grid, rpm_to_rad_s(rpm), rpm=rpm)
    return p.v_crit_m_s, p.critical_mode


# ============================================================================ the calibrated rig file

def _fmt_value(v: float) -> str:
    return f"{float(v):.6g}"


def calibrated_data(data: dict, values: dict) -> dict:
    """``data`` (a rig file's parsed YAML) with the pylon keys set to ``values`` (6 significant digits)."""
    import copy

    out = copy.deepcopy(data)
    py = out.setdefault("pylon", {})
    for k, v in values.items():
        py[k] = v if isinstance(v, (list, dict)) else float(_fmt_value(v))
    return out


def calibrated_yaml_text(text: str, values: dict, header: str, comment: str = "calibrated") -> str:
    """The rig file ``text`` with the pylon keys of ``values`` set, its comments and layout kept.

    Keys present in the ``pylon:`` block have their value replaced (the line's comment becomes
    ``# <comment>``); missing keys are added at the end of the block. ``header`` (comment lines)
    goes on top. Raises ValueError when the file has no block-style ``pylon:`` section.
    """
    lines = text.splitlines()
    start = next((i for i, ln in enumerate(lines) if re.match(r"^pylon:\s*(#.*)?$", ln)), None)
    if start is None:
        raise ValueError("no block-style 'pylon:' section")
    end = len(lines)
    for i in range(start + 1, len(lines)):
        ln = lines[i]
        if ln.strip() and not ln.startswith((" ", "\t", "#")):
            end = i
            break
    body = [i for i in range(start + 1, end) if lines[i].strip() and not lines[i].lstrip().startswith("#")]
    if not body:
        raise ValueError("empty 'pylon:' section")
    indent = re.match(r"^(\s*)", lines[body[0]]).group(1)
    last = body[-1]
    new = list(lines)
    inserts = []
    for key, v in values.items():
        pat = re.compile(rf"^{re.escape(indent)}{re.escape(key)}:\s*[^#]*?(\s*#.*)?$")
        hit = next((i for i in body if pat.match(lines[i])), None)
        line = f"{indent}{key}: {_fmt_value(v)}"
        line = f"{line:<40} # {comment}"
        if hit is not None:
            new[hit] = line
        else:
            inserts.append(line)
    new[last + 1:last + 1] = inserts
    return header + "\n".join(new) + ("\n" if text.endswith("\n") or not text else "")


def _header(cal: "Calibration", src: str, overrides: Sequence[str]) -> str:
    rpms = ", ".join(f"{p.rpm:.0f}" for p in cal.points)
    lines = [
        f"Calibrated by 'whirl calibrate' from the ground-test recording {cal.recording}",
        f"(tunnel off; {len(cal.points)} points at {rpms} rpm; {cal.model_name} model). The pylon stiffness and",
        "damping below were fitted by least squares to the identified pylon-mode frequencies and damping",
        "ratios (whirlrig.analysis.calibrate.calibrate_pylon)" + (", one value for pitch and yaw (round pylon):"
                                                                  if cal.symmetric else ":"),
    ]
    for k in cal.fitted:
        ratio = cal.fitted[k] / cal.nominal[k] if cal.nominal[k] else float("nan")
        lines.append(f"  {'pylon.' if k in PYLON_KEYS else ''}{k} = {_fmt_value(cal.fitted[k])} +- "
                     f"{cal.fitted_std.get(k, float('nan')):.2g}  (nominal {_fmt_value(cal.nominal[k])}, x{ratio:.4f})")
    vb = "none" if cal.v_crit_before is None else f"{cal.v_crit_before:.2f} m/s"
    va = "none" if cal.v_crit_after is None else f"{cal.v_crit_after:.2f} m/s"
    if cal.v_crit_interval is not None:
        va += f" (90 % interval {cal.v_crit_interval[0]:.2f}-{cal.v_crit_interval[1]:.2f} m/s)"
    lines.append(f"Predicted V_crit at {cal.v_crit_rpm:.0f} rpm: nominal {vb}, calibrated {va}.")
    lines.append(f"Everything else is the input rig file {src}" + (f" with --set {' '.join(overrides)}" if overrides
                                                                  else " unchanged") + ".")
    return "".join(f"# {ln}\n" for ln in lines) + "#\n"


def write_calibrated_rig(cal: "Calibration", config: str, overrides: Sequence[str], output: str | Path) -> str:
    """Write the calibrated rig file; returns how (``"edited"``: the input text with the pylon keys
    set, comments kept; ``"dumped"``: the data re-written, when the text could not be edited)."""
    from ..base.config import apply_overrides, config_path, load_yaml, parse_yaml

    src = config_path(config)
    text = Path(src).read_text(encoding="utf-8")
    data = load_yaml(src)
    if overrides:
        data = apply_overrides(data, overrides)
    values = cal.rig_values if cal.rig_values is not None else cal.fitted
    expected = calibrated_data(data, values)
    header = _header(cal, str(src), overrides)
    out_text, how = None, "dumped"
    if not overrides and all(not isinstance(v, (list, dict)) for v in values.values()):
        try:
            cand = calibrated_yaml_text(text, values, header)
            if parse_yaml(cand) == expected:
                out_text, how = cand, "edited"
        except ValueError:
            pass
    if out_text is None:
        import yaml

        out_text = header + yaml.safe_dump(expected, sort_keys=False, default_flow_style=False)
    out = Path(output)
    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        out.write_text(out_text, encoding="utf-8")
    except OSError as err:
        raise ConfigError(str(out), "<file>", "a writable output file", err.strerror) from err
    return how


# ============================================================================ the whole calibration

@dataclass
class _Family:
    """What differs between updating the torsion spring and the beam: the model callable, the parameters,
    and how fitted parameters become a model and rig keys."""

    fn: Any
    nominal: dict                  # reported keys, nominal
    x0: dict                       # fitted names, start
    symmetric: bool
    model_at: Any                  # params (fitted names) -> whirl model
    fitted_of: Any                 # CalibrationResult -> (fitted, std) in the reported keys
    rig_values: Any                # fitted (reported keys) -> pylon keys to write, or None for ``fitted``
    readback: Any                  # loaded rig -> dict in the reported keys
    extended: dict = field(default_factory=dict)   # calibrate_extended's keywords (BeamUpdate.extended_fit), or none


def _torsion_family(rig, model, symmetric, fit_damping, notes, flexible) -> _Family:
    from ..base.config import rig_from_dict

    nominal = nominal_pylon(rig)
    fn = PylonModel(model, nominal)
    if symmetric is None:
        symmetric = (math.isclose(nominal["stiffness_pitch_Nm_rad"], nominal["stiffness_yaw_Nm_rad"], rel_tol=1e-9)
                     and math.isclose(nominal["damping_pitch_N_m_s_rad"], nominal["damping_yaw_N_m_s_rad"],
                                      rel_tol=1e-9))
    if symmetric:
        x0 = {"stiffness_Nm_rad": 0.5 * (nominal["stiffness_pitch_Nm_rad"] + nominal["stiffness_yaw_Nm_rad"]),
              "damping_N_m_s_rad": 0.5 * (nominal["damping_pitch_N_m_s_rad"] + nominal["damping_yaw_N_m_s_rad"])}
    else:
        x0 = dict(nominal)
    damping_names = [k for k in x0 if k.startswith("damping")]
    if fit_damping and any(x0[k] <= 0 for k in damping_names):
        notes.append("nominal damping is zero: started the damping fit from 1e-4 N.m.s/rad")
        for k in damping_names:
            x0[k] = max(x0[k], 1e-4)

    def fitted_of(result):
        fitted = {k: float(v) for k, v in expand_params(result.params).items()}
        std = {}
        for k, v in result.params_std.items():
            for key in _SYMMETRIC.get(k, (k,)):
                std[key] = float(v)
        return {k: fitted.get(k, nominal[k]) for k in PYLON_KEYS}, {k: std.get(k, 0.0) for k in PYLON_KEYS}

    def model_at(params):
        d = plain_data(rig.to_dict())
        d["pylon"] = dict(d["pylon"], **{k: float(_fmt_value(v)) for k, v in expand_params(params).items()})
        return build_model(rig_from_dict(d, f"{rig.get('_source', '<rig>')} (calibrated)"), flexible=flexible)

    from ..predictions.model import build_model

    return _Family(fn, nominal, x0, bool(symmetric), model_at, fitted_of, lambda f: None,
                   lambda back: nominal_pylon(back))


def _beam_family(rig, notes) -> _Family:
    """The beam's parameters (predictions/updating.py): clamp stiffness, tip and spin inertia, modal damping,
    the tube's modulus."""
    from ..predictions.inputs import pylon_inputs
    from ..predictions.updating import BeamUpdate

    upd = BeamUpdate.from_rig(rig)
    x0 = upd.nominal()
    if upd.inputs.tube.clamp_compliance_rad_N_m <= 0:
        notes.append("the rig's clamp is rigid: the clamp stiffness fit started from 100 x E I / L")

    def fitted_of(result):
        return dict(result.params), dict(result.params_std)

    def readback(back):
        inp = pylon_inputs(back)
        return {"clamp_stiffness_Nm_rad": 1.0 / inp.tube.clamp_compliance_rad_N_m,
                "modal_damping_ratio_1": inp.damping_ratios[0], "modal_damping_ratio_2": inp.damping_ratios[1],
                "tube_modulus_scale": inp.tube.young_Pa / upd.inputs.tube.young_Pa}

    extended = upd.extended_fit(x0)
    return _Family(upd, {**x0, **extended["extra"]}, x0, False, upd.model, fitted_of, upd.rig_values, readback,
                   extended)


def _no_rotor_steps(path, points) -> None:
    if all(p.rpm < ROTOR_STILL_RPM for p in points):
        raise RigError(f"recording '{path}': the ground test has no rotor-speed steps (every window with the rotor "
                       f"still): the stiffness cannot be told from the inertia, nor the spin from the transverse "
                       f"inertia; record windows at rotor speeds up to the test speed")


def calibrate(recording: Recording | str | Path, rig, *, config: str | None = None, overrides: Sequence[str] = (),
                        output: str | Path | None = None, flexible: bool | None = None, method: str | None = None,
                        band_hz=None, symmetric: bool | None = None, fit_damping: bool = True,
                        rpm: float | None = None, v_max_m_s: float | None = None, v_step_m_s: float = 0.5,
                        predict_v_crit: bool = True) -> Calibration:
    """Update the structural model of ``rig`` on the ground-test recording ``path`` (module docstring).

    ``pylon.model: torsion_spring``: K_theta, K_psi, C_theta, C_psi; ``pylon.model: beam``: the parameters
    of :mod:`whirlrig.predictions.updating` (rigid blades). The updated V_crit carries a 90 % interval
    propagated from the fit's covariance.

    Parameters
    ----------
    recording : ground-test :class:`~whirlrig.rig.recorded.Recording`, or its path (MCAP, finished or not)
    rig : the validated rig (``load_rig(config, overrides)``)
    config, overrides : the rig file and ``--set`` overrides (to write the calibrated file)
    output : calibrated rig file to write (None: do not write)
    flexible : blade model (None: the rig's choice; False: rigid blades)
    method, band_hz : identification method and band [Hz] (default: the plan's, else auto)
    symmetric : fit one stiffness and one damping for pitch and yaw (None: when the nominal ones are equal)
    fit_damping : also fit the damping (else held at nominal)
    rpm : rotor speed of the V_crit re-prediction (default the rig's ``operating.rotor_speed_rpm``)
    v_max_m_s, v_step_m_s : speed grid of the V_crit re-prediction [m/s] (default up to 1.5 x the
        rig's highest operating speed, 0.5 m/s; the crossing itself is root-found)
    """
    from ..analysis.calibrate import calibrate_extended, calibrate_pylon
    from ..predictions.model import build_model

    data = (recording if isinstance(recording, Recording) else Recording.open(recording)).load()
    path = data.path
    notes = list(data.notes)
    acq = (data.plan_data or {}).get("acquisition") or {}
    method = method or acq.get("method") or "auto"
    if band_hz is None and acq.get("band_hz"):
        band_hz = tuple(float(x) for x in acq["band_hz"])
    steps = data.steps()
    if not steps:
        raise RigError(f"recording '{path}': no acquisition window to calibrate on")
    beam = rig.pylon.get("model") == "beam"
    try:
        model = build_model(rig, flexible=False if beam else flexible)
        fam = _beam_family(rig, notes) if beam else _torsion_family(rig, model, symmetric, fit_damping, notes,
                                                                   flexible)
    except (ModelError, ValueError, ArithmeticError, ImportError) as err:
        raise ModelError(f"the rig model cannot be built: {err}") from err
    fn, x0 = fam.fn, fam.x0
    fit = list(x0) if fit_damping else [k for k in x0 if "damping" not in k]
    if band_hz is None:
        band_hz = band_from_predictions([p for rec in steps for p in fn(x0, rec.rpm)])
        if band_hz is not None:
            notes.append(f"identification band {band_hz[0]:.2f}-{band_hz[1]:.2f} Hz from the nominal model's "
                         f"pylon modes (--band to choose)")
    points, identified, n2 = ground_test_points(steps, fn, x0, method=method, band_hz=band_hz,
                                                rotation=str(rig.operating.rotation))
    notes += n2
    if not points:
        raise RigError(f"recording '{path}': no ground-test point with an identified pylon mode "
                       f"({'; '.join(n2) or 'no window with the tunnel off'})")
    _no_rotor_steps(path, points)
    if len(points) < 2 and len(fit) > 1 and sum(len(p.modes) for p in points) < len(fit):
        notes.append("fewer measured modes than parameters: the fit is under-determined")
    result = calibrate_extended(points, fn, x0, fit=fit, **fam.extended) if fam.extended \
        else calibrate_pylon(points, fn, x0, fit=fit)
    if result.extension:
        notes.append(result.extension)
    fitted, std = fam.fitted_of(result)
    before = tuple(tuple(fn(x0, p.rpm)) for p in points)
    notes += fn.fallbacks
    if not result.success:
        notes.append(f"the least-squares fit did not converge: {result.message}")
    cal = Calibration(str(path), str(rig.get("_source", config or "")), str(output or ""), model.name,
                      fam.symmetric, points, identified, fam.nominal, fitted, std, result, before, notes=notes,
                      rig_values=fam.rig_values(fitted))
    r_hi = max(p.rpm for p in points)
    grid = np.linspace(0.0, max(1.15 * r_hi, 100.0), 16)
    cal.curves_before = mode_curves(fn, x0, grid)
    cal.curves_after = mode_curves(fn, result.params, grid)
    if predict_v_crit:
        _predict_v_crit(cal, rig, fam, model, result, rpm, v_max_m_s, v_step_m_s)
    if output is not None and config is not None:
        _write_and_read_back(cal, fam, config, overrides, output)
    return cal


def _predict_v_crit(cal, rig, fam, model, result, rpm, v_max_m_s, v_step_m_s) -> None:
    """V_crit with the nominal and the updated model, and the updated one's 90 % interval."""
    from ..predictions.updating import BeamUpdate, v_crit_interval

    op = rig.operating
    cal.v_crit_rpm = float(op.rotor_speed_rpm if rpm is None else rpm)
    hi = float(v_max_m_s if v_max_m_s is not None else 1.5 * float(op.free_stream_max_m_s))
    grid = np.arange(float(op.free_stream_min_m_s), hi + 0.5 * v_step_m_s, v_step_m_s)
    try:
        cal.v_crit_before, cal.mode_before = _v_crit(model, cal.v_crit_rpm, grid)
        cal.v_crit_after, cal.mode_after = _v_crit(fam.model_at(result.params), cal.v_crit_rpm, grid)
        if result.covariance is not None and cal.v_crit_after is not None:
            # the beam's update fits rigid blades: a flexible-blade rig's interval holds the blade model's
            # form too (predictions.updating, BeamUpdate.model_form), in quadrature with the fit's std
            cal.v_crit_model_form = fam.fn.model_form(result.params, lambda m: _v_crit(m, cal.v_crit_rpm, grid)[0],
                                                      cal.v_crit_after) if isinstance(fam.fn, BeamUpdate) else {}
            _, cal.v_crit_std, cal.v_crit_interval = v_crit_interval(
                lambda p: _v_crit(fam.model_at(p), cal.v_crit_rpm, grid)[0], result.params, result.fitted,
                result.covariance, model_form=cal.v_crit_model_form)
    except (ModelError, ValueError, ArithmeticError, np.linalg.LinAlgError) as err:
        cal.notes.append(f"V_crit not re-predicted: {err}")


def _write_and_read_back(cal, fam, config, overrides, output) -> None:
    from ..base.config import load_rig

    how = write_calibrated_rig(cal, config, overrides, output)
    if how == "dumped":
        cal.notes.append("the calibrated rig file was re-written from its data (comments of the input not kept)")
    try:
        back = fam.readback(load_rig(output))
    except ConfigError as err:
        raise ConfigError(str(output), "pylon", "a valid calibrated rig file (written from the input)",
                          str(err)) from err
    bad = [k for k in back if k in cal.fitted and not math.isclose(back[k], cal.fitted[k], rel_tol=1e-5)]
    if bad:
        raise RigError(f"calibrated rig '{output}': pylon {', '.join(bad)} read back differ from the fit "
                       f"(the rig file's pylon kind may ignore them)")
