"""Studies as data: a sweep, a 2-D stability map and a Monte-Carlo study of the whirl model.

A study holds the base rig (the raw mapping as read, its source and the ``--set`` overrides),
the parameter paths with their values or distributions, and the model options. A point of a
study is the base rig with some dotted rig keys set; every key takes this one path into the
model (``operating.rotor_speed_rpm`` included): the point's rig is validated and the model,
the rotor speed and the airspeed grid are all read from it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from ...base.config import MAX_SPEEDS, config_path, load_yaml, rig_from_dict
from ...base.errors import ConfigError

__all__ = ["RigBase", "ModelOptions", "Parameter", "Sweep", "StabilityMap", "Distribution", "UncertainInput",
           "MonteCarlo", "settings", "parse_range"]


def settings(values: Mapping[str, float]) -> list[str]:
    """``--set`` strings for ``{key: value}``."""
    return [f"{k}={float(v)!r}" for k, v in values.items()]


@dataclass(frozen=True)
class RigBase:
    """The base rig of a study: the raw mapping as read, where it came from, and its overrides."""

    data: Mapping
    source: str
    overrides: tuple = ()

    @classmethod
    def load(cls, config, overrides=()) -> "RigBase":
        path = config_path(config)
        return cls(load_yaml(path), str(path), tuple(overrides))

    def rig(self, values: Mapping[str, float] | None = None):
        """The validated rig with ``values`` ({dotted key: number}) set; ConfigError names a bad key."""
        return rig_from_dict(self.data, self.source, list(self.overrides) + settings(values or {}))

    def nominal(self, key: str, option: str = "--vary") -> Any:
        """The base rig's value at a dotted key (defaults filled in); ConfigError for a key the rig lacks."""
        node: Any = self.rig()
        for part in key.split("."):
            if isinstance(node, Mapping) and part in node:
                node = node[part]
                continue
            _check_keys(self, {key: 1.0}, option)      # the schema names an unknown key best (with a suggestion)
            raise ConfigError(option, key, "(not in the rig)", None, unknown=True)
        return node


@dataclass(frozen=True)
class ModelOptions:
    """How each point is predicted.

    rigid_blades : the rigid-blade model instead of the rig's default
    aero : False drops the aerodynamics; None: the rig's ``aero.enabled``
    v_min_m_s, v_max_m_s, v_step_m_s : airspeed grid; None: the point rig's operating range
        (``v_max_scale`` times its maximum) and step
    """

    rigid_blades: bool = False
    aero: bool | None = None
    v_min_m_s: float | None = None
    v_max_m_s: float | None = None
    v_step_m_s: float | None = None
    v_max_scale: float = 1.0

    def grid(self, rig) -> np.ndarray:
        """The airspeed grid [m/s] of a point's rig."""
        op = rig.operating
        lo = float(op.free_stream_min_m_s if self.v_min_m_s is None else self.v_min_m_s)
        hi = float(self.v_max_scale * op.free_stream_max_m_s if self.v_max_m_s is None else self.v_max_m_s)
        step = float(op.free_stream_step_m_s if self.v_step_m_s is None else self.v_step_m_s)
        for name, x in (("--v-min", lo), ("--v-max", hi), ("--v-step", step)):
            if not math.isfinite(x):
                raise ConfigError(name, name[2:].replace("-", "_"), "a finite airspeed in m/s", x)
        if step <= 0:
            raise ConfigError("--v-step", "v_step", "a positive step in m/s", step)
        if hi < lo:
            raise ConfigError("--v-max", "v_max", f"an airspeed >= v-min ({lo})", hi)
        if lo < 0:
            raise ConfigError("--v-min", "v_min", "an airspeed >= 0", lo)
        if (hi - lo) / step + 1 > MAX_SPEEDS:
            raise ConfigError("--v-step", "v_step", f"a step giving at most {MAX_SPEEDS} airspeeds", step)
        n = int(np.floor((hi - lo) / step + 1e-9)) + 1
        return lo + step * np.arange(n)


def parse_range(spec: str, option: str, count: bool = False) -> tuple[str, np.ndarray]:
    """``KEY=LO:HI:STEP`` (or ``KEY=LO:HI:N`` with ``count=True``) -> key, values."""
    what = "KEY=LO:HI:N (N points)" if count else "KEY=LO:HI:STEP"
    key, sep, rng = spec.partition("=")
    parts = rng.split(":")
    if not sep or not key.strip() or len(parts) != 3:
        raise ConfigError(option, spec, f"{what}, e.g. pylon.length_m=0.05:0.14:" + ("10" if count else "0.005"), spec)
    try:
        lo, hi, third = (float(p) for p in parts)
    except ValueError:
        raise ConfigError(option, key, f"numbers in {what}", rng) from None
    if not all(math.isfinite(x) for x in (lo, hi, third)):
        raise ConfigError(option, key, f"finite numbers in {what}", rng)
    if not hi > lo:
        raise ConfigError(option, key, "HI greater than LO", rng)
    if count:
        if third < 2 or third != int(third):
            raise ConfigError(option, key, "a whole number N >= 2 of points", parts[2])
        n = int(third)
    else:
        if not third > 0:
            raise ConfigError(option, key, "a positive STEP", parts[2])
        n = (hi - lo) / third + 1
    if n > MAX_SPEEDS:   # the same cap as the rig's airspeed grid: a study of more points is a typo
        raise ConfigError(option, key, f"at most {MAX_SPEEDS} values", rng, hint=f"{n:.3g} values")
    if count:
        values = np.linspace(lo, hi, n)
    else:
        values = lo + third * np.arange(int(np.floor((hi - lo) / third + 1e-9)) + 1)
    return key.strip(), values


@dataclass(frozen=True)
class Parameter:
    """One study axis: rig keys set together to each value (``K_theta = K_psi``)."""

    keys: tuple
    values: tuple

    @classmethod
    def from_spec(cls, spec: str, option: str, count: bool = False, log: bool = False) -> "Parameter":
        key, values = parse_range(spec, option, count=count)
        if log:
            if values[0] <= 0:
                raise ConfigError(option, key, "a positive LO for logarithmic spacing", values[0])
            values = np.geomspace(values[0], values[-1], values.size)
        keys = tuple(k.strip() for k in key.split(","))
        if not all(keys):
            raise ConfigError(option, key, "one dotted key or several joined by commas", key)
        return cls(keys, tuple(float(v) for v in values))

    @property
    def name(self) -> str:
        return ",".join(self.keys)

    def at(self, value: float) -> dict:
        return {k: float(value) for k in self.keys}


def _check_keys(base: RigBase, values: Mapping[str, float], option: str) -> None:
    """Validate the keys of a study once, up front, with the rig's own message (unknown key, range)."""
    try:
        base.rig(values)
    except ConfigError as err:
        raise ConfigError(option, err.key, err.expected, err.got, missing=err.missing, unknown=err.unknown,
                          hint=err.hint, problem=err.problem) from err


@dataclass(frozen=True)
class Sweep:
    """V_crit against one parameter (thesis Figure 4.12)."""

    base: RigBase
    parameter: Parameter
    options: ModelOptions = field(default_factory=ModelOptions)

    def points(self) -> list[dict]:
        return [self.parameter.at(v) for v in self.parameter.values]

    def check(self) -> None:
        """Every value in range, here, before the work (not in a worker)."""
        for v in self.parameter.values:
            _check_keys(self.base, self.parameter.at(v), "--param")


@dataclass(frozen=True)
class StabilityMap:
    """Largest real part of the tracked whirl modes over two parameters at one airspeed.

    ``v_m_s`` None: each point rig's ``free_stream_max_m_s``. One task per x value (a column),
    tracked along y."""

    base: RigBase
    x: Parameter
    y: Parameter
    v_m_s: float | None = None
    options: ModelOptions = field(default_factory=ModelOptions)

    def columns(self) -> list[dict]:
        return [self.x.at(x) for x in self.x.values]

    def check(self) -> None:
        """Every value of each axis in range (with the other axis's first), before the work."""
        x0, y0 = self.x.at(self.x.values[0]), self.y.at(self.y.values[0])
        for x in self.x.values:
            _check_keys(self.base, {**self.x.at(x), **y0}, "--x/--y")
        for y in self.y.values[1:]:
            _check_keys(self.base, {**x0, **self.y.at(y)}, "--x/--y")
        if self.v_m_s is not None and not (math.isfinite(self.v_m_s) and self.v_m_s >= 0):
            raise ConfigError("--v", "v", "an airspeed >= 0 in m/s", self.v_m_s)


# -- Monte-Carlo -----------------------------------------------------------------------------------
_KINDS = ("normal", "uniform", "lognormal")


@dataclass(frozen=True)
class Distribution:
    """An input distribution in absolute terms.

    normal: ``mean``, ``std``; uniform: ``low``, ``high``; lognormal: median ``mean`` and
    log-standard deviation ``std`` (the coefficient of variation c gives std = sqrt(ln(1 + c^2))).
    """

    kind: str
    a: float
    b: float

    def ppf(self, u: np.ndarray) -> np.ndarray:
        """Inverse CDF at probabilities ``u`` in (0, 1)."""
        from scipy.special import ndtri

        u = np.asarray(u, dtype=float)
        if self.kind == "uniform":
            return self.a + (self.b - self.a) * u
        z = ndtri(np.clip(u, 1e-12, 1 - 1e-12))
        if self.kind == "normal":
            return self.a + self.b * z
        return self.a * np.exp(self.b * z)

    @property
    def mean(self) -> float:
        if self.kind == "uniform":
            return 0.5 * (self.a + self.b)
        return self.a if self.kind == "normal" else self.a * math.exp(0.5 * self.b**2)

    @property
    def std(self) -> float:
        if self.kind == "uniform":
            return (self.b - self.a) / math.sqrt(12.0)
        if self.kind == "normal":
            return self.b
        return self.mean * math.sqrt(math.expm1(self.b**2))

    def describe(self) -> dict:
        names = {"normal": ("mean", "std"), "uniform": ("low", "high"), "lognormal": ("median", "log_std")}[self.kind]
        return {"kind": self.kind, names[0]: self.a, names[1]: self.b, "mean": self.mean, "std": self.std}

    @classmethod
    def parse(cls, text: str, nominal: Any, where: str, key: str) -> "Distribution":
        """``normal:S``, ``normal:S%``, ``uniform:H``, ``uniform:H%``, ``uniform:LO:HI``, ``lognormal:C%``,
        ``lognormal:S`` about the rig's ``nominal`` value (S a std, H a half-width, C a coefficient of
        variation; ``%`` relative to the nominal value, else absolute in the key's unit)."""
        kind, _, rest = str(text).strip().partition(":")
        kind = kind.strip().lower()
        expected = ("normal:S[%], uniform:H[%], uniform:LO:HI or lognormal:C[%] (S std, H half-width, "
                    "C coefficient of variation; % relative to the rig's value)")
        parts = [p.strip() for p in rest.split(":")] if rest else []
        if kind not in _KINDS or not 1 <= len(parts) <= 2 or (len(parts) == 2 and kind != "uniform"):
            raise ConfigError(where, key, expected, text)
        if isinstance(nominal, Mapping):
            raise ConfigError(where, key, "a numeric rig key, not a section", f"the section '{key}'")
        if len(parts) == 2:
            lo, hi = (_number(p, where, key, expected) for p in parts)
            if not hi > lo:
                raise ConfigError(where, key, "uniform:LO:HI with HI greater than LO", text)
            return cls("uniform", lo, hi)
        relative = parts[0].endswith("%")
        spread = _number(parts[0].rstrip("%"), where, key, expected) * (0.01 if relative else 1.0)
        if not spread > 0 or not math.isfinite(spread):
            raise ConfigError(where, key, "a positive, finite spread (a standard deviation or half-width > 0)", text)
        if isinstance(nominal, bool) or not isinstance(nominal, (int, float)) or not math.isfinite(nominal):
            raise ConfigError(where, key, "a numeric rig value to vary about (give absolute bounds with uniform:LO:HI "
                                          "where the rig has none)", nominal)
        nominal = float(nominal)
        if relative and nominal == 0:
            raise ConfigError(where, key, "an absolute spread: the rig's value is 0, so a relative one is 0 too", text)
        width = abs(nominal) * spread if relative else spread
        if kind == "normal":
            return cls("normal", nominal, width)
        if kind == "uniform":
            return cls("uniform", nominal - width, nominal + width)
        if not nominal > 0:
            raise ConfigError(where, key, "a positive rig value for a lognormal distribution", nominal)
        cv = width / nominal
        return cls("lognormal", nominal, math.sqrt(math.log1p(cv * cv)))


def _number(text: str, where: str, key: str, expected: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise ConfigError(where, key, expected, text) from None


@dataclass(frozen=True)
class UncertainInput:
    """A rig key (or several joined by commas, set to the same value) with its distribution; ``spec``
    is how it was written, ``nominal`` the rig's value."""

    key: str
    distribution: Distribution
    nominal: float | None
    spec: str = ""

    @property
    def keys(self) -> tuple:
        return tuple(k.strip() for k in self.key.split(","))

    def at(self, value: float) -> dict:
        return {k: float(value) for k in self.keys}


@dataclass(frozen=True)
class MonteCarlo:
    """V_crit uncertainty: samples of the inputs' joint distribution through the whirl model.

    ``correlation`` (d x d, or None for independent inputs) couples the inputs through a
    Gaussian copula; ``groups`` names, per input, the set its Sobol' index is computed for
    (correlated inputs share one group). ``base_samples`` N of Saltelli's design: N (g + 2)
    model runs for g groups. ``flutter_below_m_s``: the speeds whose P(V_crit < v) is reported.
    """

    base: RigBase
    inputs: tuple
    base_samples: int
    seed: int = 0
    correlation: np.ndarray | None = None
    groups: tuple | None = None
    flutter_below_m_s: tuple = ()
    options: ModelOptions = field(default_factory=ModelOptions)

    def check(self) -> None:
        if self.base_samples < 2:
            raise ConfigError("--samples", "samples", "at least 2 base samples", self.base_samples)
        if not self.inputs:
            raise ConfigError("--vary", "KEY=DIST", "at least one uncertain input (--vary or --inputs FILE)", None)
        values: dict = {}
        for u in self.inputs:
            values.update(u.at(u.distribution.ppf(0.5)))
        _check_keys(self.base, values, "--vary")
