"""A small declarative schema for YAML files (rig descriptions and test plans).

Why hand-written rather than jsonschema: the messages must name the file, the
dotted key path and what was expected in test-engineer words, and the unit is
part of every key name; a 150-line validator does that more plainly than
translating jsonschema's errors.

A schema is a :class:`Section` of :class:`Field`, nested :class:`Section` and
:class:`Variant` (a section whose keys depend on its ``kind``). Validation
returns plain nested dicts with defaults filled in; it raises
:class:`~whirlrig.base.errors.ConfigError` on the first problem.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

from .errors import ConfigError

__all__ = ["Field", "Section", "Variant", "ListOf", "validate", "Frozen", "freeze"]

_MISSING = object()


@dataclass(frozen=True)
class Field:
    """A leaf value.

    kind : "float" | "int" | "str" | "bool" | "enum" | "any" | "float_list"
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

    def expected(self) -> str:
        if self.kind == "enum":
            return "one of " + ", ".join(repr(c) for c in self.choices)
        words = {"float": "a number", "int": "a whole number", "str": "a text", "bool": "true or false",
                 "any": "a value", "float_list": "a list of numbers"}[self.kind]
        if self.positive:
            words = "a positive number" if self.kind == "float" else f"a positive {words[2:]}"
        elif self.nonneg:
            words = "a number >= 0" if self.kind == "float" else f"{words} >= 0"
        if self.minimum is not None and self.maximum is not None:
            words += f" in [{self.minimum}, {self.maximum}]"
        elif self.minimum is not None:
            words += f" >= {self.minimum}"
        elif self.maximum is not None:
            words += f" <= {self.maximum}"
        if self.doc:
            words += f" ({self.doc})"
        if self.nullable:
            words += " or null"
        return words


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


def _check_field(f: Field, v: Any, file: str, path: str) -> Any:
    if v is None and f.nullable:
        return None
    if f.kind in ("float", "int"):
        if f.kind == "int" and not (isinstance(v, int) and not isinstance(v, bool)):
            raise ConfigError(file, path, f.expected(), v)
        if not _is_number(v) or not math.isfinite(float(v)):
            raise ConfigError(file, path, f.expected(), v)
        x = float(v) if f.kind == "float" else int(v)
        if f.positive and not x > 0:
            raise ConfigError(file, path, f.expected(), v)
        if f.nonneg and not x >= 0:
            raise ConfigError(file, path, f.expected(), v)
        if f.minimum is not None and x < f.minimum:
            raise ConfigError(file, path, f.expected(), v)
        if f.maximum is not None and x > f.maximum:
            raise ConfigError(file, path, f.expected(), v)
        v = x
    elif f.kind == "str":
        if not isinstance(v, str) or not v.strip():
            raise ConfigError(file, path, f.expected(), v)
    elif f.kind == "bool":
        if not isinstance(v, bool):
            raise ConfigError(file, path, f.expected(), v)
    elif f.kind == "enum":
        if not isinstance(v, (str, int, float, bool)) or v not in f.choices:
            raise ConfigError(file, path, f.expected(), v)
    elif f.kind == "float_list":
        if not isinstance(v, (list, tuple)) or not all(_is_number(x) and math.isfinite(float(x)) for x in v):
            raise ConfigError(file, path, f.expected(), v)
        v = [float(x) for x in v]
    if f.check is not None:
        msg = f.check(v)
        if msg:
            raise ConfigError(file, path, msg, v)
    return v


def _unknown_key(file: str, path: str, key: str, allowed) -> ConfigError:
    close = difflib.get_close_matches(str(key), list(allowed), n=1)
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
                              "one of " + ", ".join(repr(k) for k in schema.variants), kind)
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
                    raise ConfigError(file, p, sub.expected(), missing=True)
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


def freeze(d: Any) -> Any:
    if isinstance(d, Mapping):
        return Frozen({k: freeze(v) for k, v in d.items()})
    if isinstance(d, list):
        return [freeze(x) for x in d]
    return d
