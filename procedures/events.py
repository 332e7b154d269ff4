"""Events: every transition, command, interlock and operator action, with a timestamp and a reason.

The machine appends one :class:`Event` per thing that happens; sinks subscribe
to the :class:`EventLog` (the runner forwards every event onto the acquisition
bus, where the recorder, the live view and the console read it). An event is
plain data and serialises to JSON as it is.

Delivery can be held (:meth:`EventLog.held`): the runner holds it while the
machine ticks and the tick's commands run, so the motor-off sequence of a trip
runs first and alone, and only then do the sinks see the events. A sink that
raises never stops the others (nor the safety loop): its error is counted.
"""

from __future__ import annotations

import enum
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from typing import Any, Callable, Iterator

__all__ = ["EventKind", "EventLevel", "Event", "EventLog", "ExitCode", "signal_exit_code"]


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
    NOTE = "note"                  # an operator's note (``note TEXT``): data {note}
    MODEL = "model"                # the ground test's model update: data {prior, updated, reason}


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
    """Process exit code of ``whirl run`` for each way a run can end.

    Every code but UNCONFIRMED means the rig was confirmed at rest at the end (rotor below
    ``safety.stopped_rpm`` by the tachometer, tunnel below ``safety.rest_tunnel_m_s`` by the
    pitot). UNCONFIRMED wins over every other code: whatever stopped the run, the rig was not
    confirmed at rest. A signal ends the run SAFE with 128 + the signal number (the shell's
    convention: SIGHUP 129, SIGINT 130, SIGQUIT 131, SIGTERM 143).
    """

    DONE = 0            # every step run, rig spun down and at rest
    ERROR = 2           # a configuration/user error before the run (the CLI's RigError)
    TRIPPED = 3         # an interlock tripped: SAFE (at rest)
    ABORTED = 4         # operator abort: SAFE (at rest)
    UNCONFIRMED = 5     # UNSAFE_UNCONFIRMED: the rig was NOT confirmed at rest
    INTERRUPTED = 130   # Ctrl-C (SIGINT): SAFE (at rest)


def signal_exit_code(signum: int) -> int:
    """Exit code of a run ended SAFE by signal ``signum`` (128 + signum)."""
    return 128 + int(signum)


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
    """Append-only list of events with subscribers (no module state: one log per run).

    ``sink_errors`` counts the exceptions sinks raised (``last_sink_error`` says the last one).
    """

    def __init__(self) -> None:
        self._events: list[Event] = []
        self._sinks: list[Callable[[Event], Any]] = []
        self._hold = 0
        self._pending: list[Event] = []
        self.sink_errors = 0
        self.last_sink_error = ""

    def subscribe(self, sink: Callable[[Event], Any]) -> None:
        self._sinks.append(sink)

    def append(self, event: Event) -> Event:
        self._events.append(event)
        if self._hold:
            self._pending.append(event)
        else:
            self._deliver(event)
        return event

    def _deliver(self, event: Event) -> None:
        for sink in list(self._sinks):
            try:
                sink(event)
            except Exception as err:  # noqa: BLE001 - a sink must never stop the others or the safety loop
                self.sink_errors += 1
                self.last_sink_error = f"{type(err).__name__}: {err}"

    @contextmanager
    def held(self) -> Iterator[None]:
        """Keep the events appended inside the block from the sinks until it ends (nestable)."""
        self._hold += 1
        try:
            yield
        finally:
            self._hold -= 1
            if not self._hold:
                pending, self._pending = self._pending, []
                for e in pending:
                    self._deliver(e)

    def __iter__(self):
        return iter(self._events)

    def __len__(self) -> int:
        return len(self._events)

    def __getitem__(self, i):
        return self._events[i]

    def of_kind(self, kind: EventKind | str) -> list[Event]:
        kind = EventKind(kind)
        return [e for e in self._events if e.kind == kind]
