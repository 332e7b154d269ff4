"""A small declarative schema for YAML files (rig descriptions and test plans).

Why hand-written rather than jsonschema: the messages must name the file, the
dotted key path and what was expected in test-engineer words, and the unit is
part of every key name; a 150-line validator does that more plainly than
translating jsonschema's errors.

A schema is a :class:`Section` of :class:`Field`, nested :class:`Section` and
:class:`Variant` (a section whose keys depend on its ``kind``). Validation
returns plain nested dicts with defaults filled in; it raises
:class:`~whirlrig.base.errors.ConfigError` on the first problem.

Limits with physical sense
--------------------------
Every numeric key has a range grounded in physics or in the hardware, and the
reason for it (``why``), so that a value typed in the wrong unit, or a huge
number that would switch an interlock off, is refused. Adding a key with its
range is one line::

    "wall_thickness_m": F("float", minimum=1e-4, maximum=0.05, why="0.1 mm foil to a 5 cm wall"),

* ``minimum`` / ``maximum`` are inclusive (``positive`` / ``nonneg`` add > 0 / >= 0);
  for a ``float_list`` they bound every item.
* The unit comes from the key name's suffix (``_m``, ``_rpm``, ``_Pa``, ``_s``, ...; see
  :data:`UNITS`), or from ``unit=`` when the name does not end in one. A value out of
  range that would be in range in a unit often confused with it gets the hint
  ``did you mean 135 mm (0.135 m)?`` (``pylon.length_m=135``), ``209.4 rad/s (2000 rpm)``
  or ``2.8 GPa``. Add a confusion to :data:`UNITS`, never a special case.
* Every number is checked finite and to fit in a float (a 400-digit integer is refused
  with a short message, never an ``OverflowError``).
* ``tests/base/test_schema_limits.py`` walks every schema and fails on a numeric key
  without ``minimum``, ``maximum`` and ``why``; :func:`ranges` lists them all.

Enumerated keys (``kind="enum"``, a :class:`Variant`'s ``kind``) and unknown keys get
``did you mean 'era'?`` from the allowed names.
"""

from __future__ import annotations

import difflib
import math
import sys
from dataclasses import dataclass, field
from functools import lru_cache
from typing import Any, Callable, Iterator, Mapping

from .errors import ConfigError

__all__ = ["Field", "Section", "Variant", "ListOf", "validate", "Frozen", "freeze", "plain_data", "Unit", "UNITS", "unit_for",
           "ranges", "iter_fields"]


@dataclass(frozen=True)
class Unit:
    """A unit as it ends key names, and the units people confuse it with.

    ``confusions``: ``(name, factor, offset)``: a value ``x`` typed in ``name`` is
    ``x * factor + offset`` in this unit (``("mm", 1e-3, 0.0)`` for metres).
    """

    symbol: str
    confusions: tuple = ()


_TWO_PI = 2.0 * math.pi
_DEG = math.pi / 180.0

#: unit of a key by the suffix of its name (the longest suffix wins: ``_m_s`` before ``_s``)
UNITS: dict[str, Unit] = {
    "m": Unit("m", (("mm", 1e-3, 0.0), ("cm", 1e-2, 0.0))),
    "m_s": Unit("m/s", (("km/h", 1 / 3.6, 0.0),)),
    "m_s2": Unit("m/s2", (("g", 9.80665, 0.0),)),
    "m2_s": Unit("m2/s", (("mm2/s (cSt)", 1e-6, 0.0),)),
    "rpm": Unit("rpm", (("rad/s", 60.0 / _TWO_PI, 0.0), ("Hz (rev/s)", 60.0, 0.0))),
    "hz": Unit("Hz", (("rpm", 1 / 60.0, 0.0), ("rad/s", 1 / _TWO_PI, 0.0))),
    "Pa": Unit("Pa", (("GPa", 1e9, 0.0), ("MPa", 1e6, 0.0), ("kPa", 1e3, 0.0))),
    "kg": Unit("kg", (("g", 1e-3, 0.0),)),
    "kg_m": Unit("kg/m (or kg.m)"),
    "kg_m2": Unit("kg.m2", (("kg.mm2", 1e-6, 0.0), ("g.cm2", 1e-7, 0.0))),
    "kg_m3": Unit("kg/m3", (("g/cm3", 1e3, 0.0),)),
    "s": Unit("s", (("ms", 1e-3, 0.0), ("min", 60.0, 0.0))),
    "rad": Unit("rad", (("deg", _DEG, 0.0),)),
    "1_rad": Unit("1/rad", (("1/deg", 1 / _DEG, 0.0),)),
    "rad_s2": Unit("rad/s2", (("deg/s2", _DEG, 0.0),)),
    "deg": Unit("deg", (("rad", 1 / _DEG, 0.0),)),
    "percent": Unit("%", (("as a fraction", 100.0, 0.0),)),
    "percent_s": Unit("%/s"),
    "fraction": Unit("", (("%", 0.01, 0.0),)),
    "ratio": Unit("", (("%", 0.01, 0.0),)),
    "V": Unit("V", (("mV", 1e-3, 0.0),)),
    "V_s_rad": Unit("V.s/rad", (("V/krpm", 60.0 / (1000.0 * _TWO_PI), 0.0),)),
    "A": Unit("A", (("mA", 1e-3, 0.0),)),
    "ohm": Unit("ohm", (("mohm", 1e-3, 0.0),)),
    "K": Unit("K", (("degC", 1.0, 273.15),)),
    "N": Unit("N", (("kN", 1e3, 0.0),)),
    "N_m": Unit("N/m", (("N/mm", 1e3, 0.0),)),
    "Nm": Unit("N.m", (("N.mm", 1e-3, 0.0),)),
    "Nm_rad": Unit("N.m/rad", (("N.m/deg", 1 / _DEG, 0.0), ("N.mm/rad", 1e-3, 0.0))),
    "Nm_s_rad": Unit("N.m.s/rad", (("N.mm.s/rad", 1e-3, 0.0),)),
    "N_m_s_rad": Unit("N.m.s/rad", (("N.mm.s/rad", 1e-3, 0.0),)),
    "N_m_s": Unit("N.m.s", (("N.mm.s", 1e-3, 0.0),)),
    "N_m2": Unit("N.m2", (("N.mm2", 1e-6, 0.0),)),
    "N_s": Unit("N.s"),
    "N_s_m2": Unit("N.s/m2"),
    "ppm": Unit("ppm"),
    "lsb": Unit("LSB"),
    "lsb_per_g": Unit("LSB/g"),
}
_SUFFIXES = sorted(UNITS, key=len, reverse=True)


@lru_cache(maxsize=None)
def unit_for(key: str) -> Unit | None:
    """The :class:`Unit` a key name ends in (``"length_m"`` -> m), or None."""
    return next((UNITS[s] for s in _SUFFIXES if key.endswith("_" + s)), None)


_MISSING = object()


@dataclass(frozen=True)
class Field:
    """A leaf value.

    kind : "float" | "int" | "str" | "bool" | "enum" | "any" | "float_list"
    minimum, maximum : inclusive bounds (every item of a float_list)
    why : the physical or hardware reason of the bounds (shown in the message)
    unit : the unit's suffix in :data:`UNITS` when the key name does not end in it
    """

    kind: str
    doc: str = ""
    required: bool = True
    default: Any = None
    positive: bool = False
    nonneg: bool = False
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple = ()
    nullable: bool = False
    check: Callable[[Any], str | None] | None = None  # returns an error text or None
    why: str = ""
    unit: str | None = None

    def unit_of(self, key: str) -> Unit | None:
        """This field's unit, given its key name."""
        return UNITS.get(self.unit) if self.unit is not None else unit_for(key)

    def bounds(self) -> str:
        """``[lo, hi]``, ``(0, hi]``, ``>= lo`` ... or ``""``."""
        lo = self.minimum if self.minimum is not None else (0 if (self.positive or self.nonneg) else None)
        left = "(" if self.positive and (self.minimum is None or self.minimum <= 0) else "["
        if lo is not None and self.maximum is not None:
            return f"{left}{lo:g}, {self.maximum:g}]"
        if lo is not None:
            return f"> {lo:g}" if left == "(" else f">= {lo:g}"
        return "" if self.maximum is None else f"<= {self.maximum:g}"

    def expected(self, key: str = "") -> str:
        if self.kind == "enum":
            words = "one of " + ", ".join(repr(c) for c in self.choices)
            return words + (f" ({self.doc})" if self.doc else "")
        words = {"float": "a number", "int": "a whole number", "str": "a text", "bool": "true or false",
                 "any": "a value", "float_list": "a list of numbers"}[self.kind]
        if self.kind in ("float", "int", "float_list"):
            if self.positive or (self.minimum is not None and self.minimum > 0):
                words = ("a list of positive numbers" if self.kind == "float_list"
                         else words.replace("a ", "a positive ", 1))
            b = self.bounds()
            if b:
                words += f" in {b}" if b[0] in "[(" else f" {b}"
            u = self.unit_of(key)
            if u is not None and u.symbol:
                words += f" {u.symbol}"
        notes = "; ".join(x for x in (self.doc, self.why) if x)
        if notes:
            words += f" ({notes})"
        if self.nullable:
            words += " or null"
        return words

    def in_range(self, x: float) -> bool:
        if self.positive and not x > 0:
            return False
        if self.nonneg and not x >= 0:
            return False
        if self.minimum is not None and x < self.minimum:
            return False
        return self.maximum is None or x <= self.maximum


@dataclass(frozen=True)
class Section:
    fields: Mapping[str, Any]
    doc: str = ""
    required: bool = True
    open: bool = False  # accept unknown keys (kept as they are)


@dataclass(frozen=True)
class Variant:
    """A section whose allowed keys depend on the value of ``key`` (default ``kind``)."""

    variants: Mapping[str, Section]
    key: str = "kind"
    doc: str = ""
    required: bool = True
    default_kind: str | None = None


@dataclass(frozen=True)
class ListOf:
    item: Any
    doc: str = ""
    required: bool = True
    min_items: int = 0


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


_FLOAT_MAX = sys.float_info.max


def _number(f: Field, v: Any, file: str, path: str, key: str) -> float | int:
    """``v`` as a finite number that fits in a float and lies in the field's range."""
    if not _is_number(v):
        raise ConfigError(file, path, f.expected(key), v)
    if isinstance(v, int) and not -_FLOAT_MAX <= v <= _FLOAT_MAX:
        raise ConfigError(file, path, f.expected(key), v, hint="too large to be a number of this rig")
    x = float(v)
    if not math.isfinite(x):
        raise ConfigError(file, path, f.expected(key), v)
    if not f.in_range(x):
        raise ConfigError(file, path, f.expected(key), v, hint=_unit_hint(f, x, key))
    return x


def _unit_hint(f: Field, x: float, key: str) -> str:
    """``did you mean 135 mm (0.135 m)?`` when ``x`` in a unit often confused with the key's is in range."""
    u = f.unit_of(key)
    if u is None:
        return ""
    fits = [f"{x:g} {name} ({f'{x * factor + offset:.6g} {u.symbol}'.strip()})" for name, factor, offset in u.confusions
            if f.in_range(x * factor + offset)]
    return f"did you mean {' or '.join(fits)}?" if fits else ""


def _did_you_mean(v: Any, allowed) -> str:
    """``did you mean 'era'?``: the same name in another case, a name it starts, or the closest one."""
    if not isinstance(v, str) or not v.strip():
        return ""
    names, low = [str(a) for a in allowed], v.strip().lower()
    close = ([n for n in names if n.lower() == low] or [n for n in names if n.lower().startswith(low)]
             or difflib.get_close_matches(low, names, n=1, cutoff=0.5))
    return f"did you mean '{close[0]}'?" if close else ""


def _leaf_key(path: str) -> str:
    return path.rsplit(".", 1)[-1].split("[", 1)[0]


def _check_field(f: Field, v: Any, file: str, path: str) -> Any:
    if v is None and f.nullable:
        return None
    key = _leaf_key(path)
    if f.kind in ("float", "int"):
        if f.kind == "int" and not (isinstance(v, int) and not isinstance(v, bool)):
            raise ConfigError(file, path, f.expected(key), v)
        x = _number(f, v, file, path, key)
        v = x if f.kind == "float" else int(v)
    elif f.kind == "str":
        if not isinstance(v, str) or not v.strip():
            raise ConfigError(file, path, f.expected(key), v)
    elif f.kind == "bool":
        if not isinstance(v, bool):
            raise ConfigError(file, path, f.expected(key), v)
    elif f.kind == "enum":
        if not isinstance(v, (str, int, float, bool)) or v not in f.choices:
            raise ConfigError(file, path, f.expected(key), v, hint=_did_you_mean(v, f.choices))
    elif f.kind == "float_list":
        if not isinstance(v, (list, tuple)):
            raise ConfigError(file, path, f.expected(key), v)
        v = [_number(f, x, file, f"{path}[{i}]", key) for i, x in enumerate(v)]
    if f.check is not None:
        msg = f.check(v)
        if msg:
            raise ConfigError(file, path, msg, v)
    return v


def _unknown_key(file: str, path: str, key: str, allowed) -> ConfigError:
    close = difflib.get_close_matches(str(key), [str(a) for a in allowed], n=1)
    hint = f" (did you mean '{close[0]}'?)" if close else ""
    where = f"{path}.{key}" if path else str(key)
    return ConfigError(file, where, (hint.strip() + "; " if hint else "") + "allowed here: " + ", ".join(sorted(allowed)),
                       key, unknown=True)


def validate(schema: Any, data: Any, file: str, path: str = "") -> Any:
    """Validate ``data`` against ``schema``; return it with defaults filled in."""
    if isinstance(schema, Field):
        return _check_field(schema, data, file, path)
    if isinstance(schema, ListOf):
        if not isinstance(data, list) or len(data) < schema.min_items:
            n = f" with at least {schema.min_items} items" if schema.min_items else ""
            raise ConfigError(file, path, f"a list{n}" + (f" ({schema.doc})" if schema.doc else ""), data)
        return [validate(schema.item, d, file, f"{path}[{i}]") for i, d in enumerate(data)]
    if isinstance(schema, Variant):
        if not isinstance(data, Mapping):
            raise ConfigError(file, path, "a mapping of keys" + (f" ({schema.doc})" if schema.doc else ""), data)
        kind = data.get(schema.key, schema.default_kind)
        if not isinstance(kind, str) or kind not in schema.variants:
            raise ConfigError(file, f"{path}.{schema.key}" if path else schema.key,
                              "one of " + ", ".join(repr(k) for k in schema.variants), kind,
                              hint=_did_you_mean(kind, schema.variants))
        sub = dict(data)
        sub.pop(schema.key, None)
        out = validate(schema.variants[kind], sub, file, path)
        out[schema.key] = kind
        return out
    if isinstance(schema, Section):
        if not isinstance(data, Mapping):
            raise ConfigError(file, path or "<top level>", "a mapping of keys" + (f" ({schema.doc})" if schema.doc else ""), data)
        out: dict = {}
        allowed = set(schema.fields)
        for key in data:
            if key not in allowed and not schema.open:
                raise _unknown_key(file, path, key, allowed)
        for key, sub in schema.fields.items():
            p = f"{path}.{key}" if path else key
            if key in data:
                out[key] = validate(sub, data[key], file, p)
            elif isinstance(sub, Field):
                if sub.required and sub.default is None and not sub.nullable:
                    raise ConfigError(file, p, sub.expected(key), missing=True)
                out[key] = sub.default
            elif getattr(sub, "required", True):
                raise ConfigError(file, p, getattr(sub, "doc", "") or "a section", missing=True)
            else:
                out[key] = None
        if schema.open:
            for key in data:
                if key not in allowed:
                    out[key] = data[key]
        return out
    raise TypeError(f"bad schema node {schema!r}")


def iter_fields(schema: Any, path: str = "") -> Iterator[tuple[str, Field]]:
    """Every ``(dotted key, Field)`` of a schema (variants as ``pylon<clamped_tube>.length_m``)."""
    if isinstance(schema, Field):
        yield path, schema
    elif isinstance(schema, ListOf):
        yield from iter_fields(schema.item, f"{path}[]")
    elif isinstance(schema, Variant):
        for kind, sub in schema.variants.items():
            yield from iter_fields(sub, f"{path}<{kind}>")
    elif isinstance(schema, Section):
        for key, sub in schema.fields.items():
            yield from iter_fields(sub, f"{path}.{key}" if path else key)


def ranges(schema: Any) -> list[tuple[str, str, str]]:
    """``(key, range with unit, reason)`` of every numeric key (for the README and reports)."""
    out = []
    for key, f in iter_fields(schema):
        if f.kind in ("float", "int", "float_list"):
            u = f.unit_of(_leaf_key(key.replace("<", ".").replace(">", "")))
            unit = "" if u is None or not u.symbol else " " + u.symbol
            out.append((key, f.bounds() + unit, f.why))
    return out


class Frozen(Mapping):
    """Read-only attribute view of a validated mapping: ``rig.pylon.length_m``."""

    __slots__ = ("_d",)

    def __init__(self, d: Mapping):
        object.__setattr__(self, "_d", dict(d))

    def __getattr__(self, name: str) -> Any:
        try:
            return self._d[name]
        except KeyError:
            raise AttributeError(name) from None

    def __setattr__(self, name, value):
        raise AttributeError("configuration is read-only; use --set or replace() to change it")

    def __getitem__(self, k):
        return self._d[k]

    def __iter__(self):
        return iter(self._d)

    def __len__(self):
        return len(self._d)

    def __repr__(self):
        return f"Frozen({self._d!r})"

    def to_dict(self) -> dict:
        return {k: (v.to_dict() if isinstance(v, Frozen) else [x.to_dict() if isinstance(x, Frozen) else x for x in v] if isinstance(v, list) else v) for k, v in self._d.items()}


def plain_data(x: Any) -> Any:
    """``x`` (a rig's or plan's ``to_dict()``, or parsed YAML) as its file would state it: the optional
    sections left out (``None``) and the private keys (``_source``, ``_dir``) dropped, recursively -
    what ``rig_from_dict`` / ``plan_from_dict`` take back."""
    if isinstance(x, Mapping):
        return {k: plain_data(v) for k, v in x.items() if v is not None and not str(k).startswith("_")}
    if isinstance(x, list):
        return [plain_data(v) for v in x]
    return x


def freeze(d: Any) -> Any:
    if isinstance(d, Mapping):
        return Frozen({k: freeze(v) for k, v in d.items()})
    if isinstance(d, list):
        return [freeze(x) for x in d]
    return d
