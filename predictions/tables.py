"""One reader for the numeric CSV tables of ``predictions/data`` (blade geometry, polars,
propeller performance): ``#`` comment lines, a header line, numeric rows.

Every bad value gives a :class:`~whirlrig.base.errors.ConfigError` naming the file, the
line and the column, and saying what was expected. The file is streamed line by line
(:func:`whirlrig.base.files.iter_lines`): only a regular UTF-8 file of at most 32 MiB is
read, so ``/dev/zero``, a FIFO or a binary file given as a table gets one clear line.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Mapping, Sequence

import numpy as np

from ..base.errors import ConfigError
from ..base.files import TABLE_MAX_BYTES, iter_lines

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
    src = str(path)
    comments: list = []
    lines = ((n, ln.strip()) for n, ln in iter_lines(path, what, TABLE_MAX_BYTES))
    rows = _data_rows(lines, comments)
    first = next(rows, None)
    if first is None:
        raise ConfigError(src, "<header>", "a header line with columns " + ", ".join(required), "an empty file")
    header = [h.strip() if keep_case else h.strip().lower() for h in next(csv.reader([first[1]]))]
    missing = [c for c in required if c not in header]
    if missing:
        extra = f" (and optionally {', '.join(optional)})" if optional else ""
        raise ConfigError(src, f"column '{missing[0]}'", "columns " + ", ".join(required) + extra + " in the header line",
                          ", ".join(header))
    cols = header if all_columns else list(required) + [c for c in optional if c in header]
    idx = {c: header.index(c) for c in cols}
    data: dict = {c: [] for c in cols}
    checks = checks or {}
    numbers = []
    for n, text in rows:
        row = next(csv.reader([text]))
        for c in cols:
            data[c].append(_value(src, n, c, row, idx[c], checks.get(c)))
        numbers.append(n)
    return NumericTable({c: np.array(v, dtype=float) for c, v in data.items()}, numbers, comments, src)


def _data_rows(lines, comments: list):
    """The non-empty, non-comment lines ``(number, text)``; comment lines go to ``comments``."""
    for n, s in lines:
        if s.startswith("#"):
            comments.append((n, s.lstrip("#").strip()))
        elif s:
            yield n, s


def _value(src: str, n: int, c: str, row: list, i: int, check) -> float:
    key = f"line {n}, column '{c}'"
    try:
        raw = row[i]
    except IndexError:
        raise ConfigError(src, key, "a value in every column", "a short row") from None
    try:
        v = float(raw)
    except ValueError:
        raise ConfigError(src, key, "a number", raw.strip()) from None
    if not math.isfinite(v):
        raise ConfigError(src, key, "a finite number", raw.strip())
    if check is not None and not check[0](v):
        raise ConfigError(src, key, check[1], v)
    return v
