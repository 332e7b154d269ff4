"""Events: every transition, command, interlock and operator action, with a timestamp and a reason.

The machine appends one :class:`Event` per thing that happens; sinks (the
recorder, the live view, the status display) subscribe to the
:class:`EventLog`. An event is plain data and serialises to JSON as it is.
"""

from __future__ import annotations

import enum
from dataclasses import asdict, dataclass, field
from typing import Any, Callable

__all__ = ["EventKind", "EventLevel", "Event", "EventLog", "ExitCode"]


class EventKind(str, enum.Enum):
    TRANSITION = "transition"      # state change: data {from, to}
    COMMAND = "command"            # a command the machine issued: data {command fields}
    INTERLOCK = "interlock"        # an interlock tripped / cleared: data {interlock, tripped}
    OPERATOR = "operator"          # pause, resume, skip, abort, ack (accepted or rejected)
    PROMPT = "prompt"              # a question to the operator (tap the pylon, set the tunnel)
    ASSESSMENT = "assessment"      # identification result of a step
    DECISION = "decision"          # go / hold / stop after ASSESS
    INFO = "info"                  # anything else worth a line in the log (settle restarted, ...)
    DEVICE = "device"              # a device error or timeout seen by the runner


class EventLevel(enum.IntEnum):
    """Severity of an event: the levels of Foxglove's ``foxglove.Log`` schema, so that a recorded
    event maps one to one onto a Log message. The console shows every WARNING and above."""

    UNKNOWN = 0
    DEBUG = 1
    INFO = 2
    WARNING = 3
    ERROR = 4
    FATAL = 5


class ExitCode(enum.IntEnum):
    """Process exit code of ``whirl run`` for each way a run can end."""

    DONE = 0            # every step run, rig spun down
    ERROR = 2           # a configuration/user error before the run (the CLI's RigError)
    TRIPPED = 3         # an interlock tripped: SAFE
    ABORTED = 4         # operator abort: SAFE
    INTERRUPTED = 130   # Ctrl-C: SAFE (the shell convention for SIGINT)


@dataclass(frozen=True)
class Event:
    """One thing that happened.

    Attributes
    ----------
    t_ns : int
        Clock time of the tick it happened in [ns].
    kind : EventKind
    state : str
        Procedure state when it happened (after a transition: the new state).
    step : int
        Index of the current tunnel-speed step, -1 before the first.
    message : str
        One readable line (the reason).
    data : dict
        Machine-readable details.
    level : EventLevel
        Severity (INFO by default); WARNING and above always reach the console.
    """

    t_ns: int
    kind: EventKind
    state: str
    step: int
    message: str
    data: dict = field(default_factory=dict)
    level: EventLevel = EventLevel.INFO

    def to_json(self) -> dict:
        d = asdict(self)
        d["kind"] = self.kind.value
        d["level"] = self.level.name
        return d

    def __str__(self) -> str:
        return f"{self.t_ns / 1e9:10.3f} s  {self.state:<9} {self.kind.value:<10} {self.message}"


class EventLog:
    """Append-only list of events with subscribers (no module state: one log per run)."""

    def __init__(self) -> None:
        self._events: list[Event] = []
        self._sinks: list[Callable[[Event], Any]] = []

    def subscribe(self, sink: Callable[[Event], Any]) -> None:
        self._sinks.append(sink)

    def append(self, event: Event) -> Event:
        self._events.append(event)
        for sink in list(self._sinks):
            sink(event)
        return event

    def __iter__(self):
        return iter(self._events)

    def __len__(self) -> int:
        return len(self._events)

    def __getitem__(self, i):
        return self._events[i]

    def of_kind(self, kind: EventKind | str) -> list[Event]:
        kind = EventKind(kind)
        return [e for e in self._events if e.kind == kind]
