"""One injectable clock (ARCHITECTURE.md: "One clock").

Everything that needs time receives a :class:`Clock`. Nothing in the package
calls ``time.time()`` or ``time.sleep()`` directly: real runs use
:class:`MonotonicClock`, simulated runs and tests use :class:`SimClock`, whose
``sleep`` advances simulated time instantly, so a simulated campaign is
deterministic and much faster than real time.
"""

from __future__ import annotations

import time
from typing import Protocol, runtime_checkable

__all__ = ["Clock", "MonotonicClock", "SimClock", "NS_PER_S", "SIM_EPOCH_NS"]

NS_PER_S = 1_000_000_000

#: Unix time of a simulated clock's zero [ns]: 2025-01-01T00:00:00Z. A fixed date keeps simulated
#: recordings deterministic while their log times are still Unix-epoch nanoseconds.
SIM_EPOCH_NS = 1_735_689_600 * NS_PER_S


@runtime_checkable
class Clock(Protocol):
    """Monotonic time source in integer nanoseconds."""

    def now_ns(self) -> int: ...

    def sleep(self, seconds: float) -> None: ...

    def now_s(self) -> float: ...


class MonotonicClock:
    """The host's monotonic clock (``time.monotonic_ns``)."""

    def now_ns(self) -> int:
        return time.monotonic_ns()

    def now_s(self) -> float:
        return time.monotonic_ns() / NS_PER_S

    def sleep(self, seconds: float) -> None:
        if seconds > 0:
            time.sleep(seconds)

    def epoch_ns(self) -> int:
        """Unix time of this clock's zero [ns] (the host's calendar clock, read now): what dates a
        recording, so that runs of two machines line up. Never used for timing."""
        return time.time_ns() - time.monotonic_ns()


class SimClock:
    """Simulated time: starts at ``start_ns`` and only moves when told.

    ``sleep(dt)`` and ``advance(dt)`` move time forward by ``dt`` seconds
    without waiting. Listeners registered with :meth:`on_advance` are called
    with the new time after every move, which is how the simulated rig's
    physics is stepped in lock-step with the code under test.
    """

    def __init__(self, start_ns: int = 0):
        if start_ns < 0:
            raise ValueError(f"start_ns must be >= 0, got {start_ns}")
        self._t = int(start_ns)
        self._listeners: list = []

    def now_ns(self) -> int:
        return self._t

    def now_s(self) -> float:
        return self._t / NS_PER_S

    def advance(self, seconds: float) -> None:
        if seconds < 0:
            raise ValueError(f"cannot move simulated time backwards by {seconds} s")
        self.advance_ns(int(round(seconds * NS_PER_S)))

    def advance_ns(self, dt_ns: int) -> None:
        if dt_ns < 0:
            raise ValueError(f"cannot move simulated time backwards by {dt_ns} ns")
        self._t += int(dt_ns)
        for fn in list(self._listeners):
            fn(self._t)

    def sleep(self, seconds: float) -> None:
        if seconds > 0:
            self.advance(seconds)

    def epoch_ns(self) -> int:
        """Unix time of this clock's zero [ns]: the fixed :data:`SIM_EPOCH_NS` (deterministic)."""
        return SIM_EPOCH_NS

    def on_advance(self, fn) -> None:
        """Call ``fn(now_ns)`` after every advance of simulated time."""
        self._listeners.append(fn)
