"""One reader for the numeric CSV tables of ``predictions/data`` (blade geometry, polars,
propeller performance): ``#`` comment lines, a header line, numeric rows.

Every bad value gives a :class:`~whirlrig.base.errors.ConfigError` naming the file, the
line and the column, and saying what was expected.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Mapping, Sequence

import numpy as np

from ..base.errors import ConfigError

__all__ = ["NumericTable", "read_numeric_table"]


@dataclass(frozen=True)
class NumericTable:
    """Columns by name (lower case unless read with ``keep_case``), the file line of each row,
    and the comment lines."""

    columns: dict
    lines: list
    comments: list          # (line number, text after '#')
    source: str


def read_numeric_table(path: str | Path, required: Sequence[str], *, optional: Sequence[str] = (),
                       all_columns: bool = False, keep_case: bool = False, what: str = "CSV table",
                       checks: Mapping[str, tuple[Callable[[float], bool], str]] | None = None) -> NumericTable:
    """Read ``path``; return the ``required`` (and present ``optional``) columns as float arrays.

    Parameters
    ----------
    required : columns that must be in the header (any order; extra columns are ignored)
    optional : columns read when present
    all_columns : read every header column (``required`` still enforced)
    keep_case : keep the header's case (``thrust_N``) instead of lower-casing the names
    what : the kind of file, for the messages ("a readable <what>")
    checks : column -> (predicate on the value, what was expected), e.g.
        ``{"cd": (lambda v: v >= 0, "a drag coefficient >= 0")}``
    """
    path = Path(path)
    src = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise ConfigError(src, "<file>", f"a readable {what}", err.strerror) from err
    comments, rows = [], []
    for n, ln in enumerate(text.splitlines(), 1):
        s = ln.strip()
        if s.startswith("#"):
            comments.append((n, s.lstrip("#").strip()))
        elif s:
            rows.append((n, s))
    if not rows:
        raise ConfigError(src, "<header>", "a header line with columns " + ", ".join(required), "an empty file")
    reader = csv.reader([s for _, s in rows])
    header = [h.strip() if keep_case else h.strip().lower() for h in next(reader)]
    missing = [c for c in required if c not in header]
    if missing:
        extra = f" (and optionally {', '.join(optional)})" if optional else ""
        raise ConfigError(src, f"column '{missing[0]}'", "columns " + ", ".join(required) + extra + " in the header line",
                          ", ".join(header))
    cols = header if all_columns else list(required) + [c for c in optional if c in header]
    idx = {c: header.index(c) for c in cols}
    data: dict = {c: [] for c in cols}
    checks = checks or {}
    for (n, _), row in zip(rows[1:], reader):
        for c in cols:
            key = f"line {n}, column '{c}'"
            try:
                raw = row[idx[c]]
            except IndexError:
                raise ConfigError(src, key, "a value in every column", "a short row") from None
            try:
                v = float(raw)
            except ValueError:
                raise ConfigError(src, key, "a number", raw.strip()) from None
            if not math.isfinite(v):
                raise ConfigError(src, key, "a finite number", raw.strip())
            if c in checks and not checks[c][0](v):
                raise ConfigError(src, key, checks[c][1], v)
            data[c].append(v)
    return NumericTable({c: np.array(v, dtype=float) for c, v in data.items()}, [n for n, _ in rows[1:]],
                        comments, src)
