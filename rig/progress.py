"""Progress bars of the long commands (sweep, map, uq, analyze, calibrate, identification of many steps).

One helper for all of them: a ``tqdm`` bar on standard error when it is a terminal, nothing
otherwise (pipes, files, CI logs and ``--json`` output stay clean). ``WHIRL_PROGRESS=0`` turns
the bars off, ``WHIRL_PROGRESS=1`` forces them (e.g. under a terminal multiplexer that hides
the terminal). tqdm is imported only when a bar is shown.

>>> with progress_bar(3, "points") as advance:
...     for _ in range(3):
...         advance(1)
>>> [x for x in tracked([1, 2], "steps")]
[1, 2]
"""

from __future__ import annotations

import os
import sys
from contextlib import contextmanager
from typing import Callable, Iterable, Iterator, TypeVar

__all__ = ["progress_bar", "tracked", "progress_enabled"]

T = TypeVar("T")


def progress_enabled(stream=None) -> bool:
    """Whether a bar would be shown on ``stream`` (standard error by default)."""
    forced = os.environ.get("WHIRL_PROGRESS", "").strip()
    if forced in ("0", "1"):
        return forced == "1"
    stream = sys.stderr if stream is None else stream
    isatty = getattr(stream, "isatty", None)
    return bool(isatty and isatty())


@contextmanager
def progress_bar(total: int, desc: str, unit: str = "point", stream=None) -> Iterator[Callable[[int], None]]:
    """``with progress_bar(n, "whirl sweep") as advance: ... advance(k)``: k more of n done."""
    stream = sys.stderr if stream is None else stream
    if total < 1 or not progress_enabled(stream):
        yield lambda n=1: None
        return
    from tqdm import tqdm

    bar = tqdm(total=total, desc=desc, unit=unit, file=stream, leave=False, dynamic_ncols=True, mininterval=0.2)
    try:
        yield bar.update
    finally:
        bar.close()


def tracked(items: Iterable[T], desc: str, unit: str = "step", total: int | None = None, stream=None) -> Iterator[T]:
    """Iterate ``items`` with a progress bar (see :func:`progress_bar`)."""
    if total is None:
        try:
            total = len(items)  # type: ignore[arg-type]
        except TypeError:
            total = 0
    with progress_bar(total, desc, unit, stream) as advance:
        for item in items:
            yield item
            advance(1)
