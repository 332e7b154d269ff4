"""Operator input: pause, resume, skip, abort, ack, from stdin or from a script.

The runner calls ``operator.poll()`` once per tick (never blocks) and
``operator.prompt(text)`` when the machine asks something. Real runs use
:class:`StdinOperator` (a reader thread feeding a queue, so the safety loop
never waits on the keyboard); tests and ``--fast`` rehearsals use
:class:`ScriptedOperator`, which can also answer prompts by itself after a
simulated delay.
"""

from __future__ import annotations

import queue
import sys
import threading
from typing import IO, Iterable

from ..base.clock import NS_PER_S, Clock

__all__ = ["Operator", "NullOperator", "ScriptedOperator", "StdinOperator"]


class Operator:
    """Base class: no input."""

    def poll(self) -> list[str]:
        return []

    def prompt(self, text: str) -> None:
        pass

    def close(self) -> None:
        pass


class NullOperator(Operator):
    """Nobody at the keyboard (prompts go unanswered until they time out)."""


class ScriptedOperator(Operator):
    """Words at given times on the run's clock, and optional automatic answers to prompts.

    Parameters
    ----------
    clock : Clock
    script : iterable of (t_s, word)
        ``(12.5, "pause")``: say ``pause`` at the first tick at or after 12.5 s.
    auto_ack_s : float or None
        Answer every prompt with ``ack`` this long after it (a simulated operator tapping
        the pylon, working through the checklist); None: never.
    auto_go : iterable of str or None, optional
        Answer the hold points (prompts asking for ``'go'``), ``auto_ack_s`` after each, with these
        words in turn (``go``, ``stop``, or None: leave that hold point unanswered); ``go`` once they
        run out. Without it the hold points go unanswered.
    """

    def __init__(self, clock: Clock, script: Iterable[tuple] = (), auto_ack_s: float | None = None,
                 auto_go: Iterable[str | None] | None = None):
        self.clock = clock
        self._script = sorted(((int(round(float(t) * NS_PER_S)), str(w)) for t, w in script), key=lambda x: x[0])
        self.auto_ack_ns = None if auto_ack_s is None else int(round(auto_ack_s * NS_PER_S))
        self.auto_go = None if auto_go is None else list(auto_go)
        self.prompts: list[tuple[int, str]] = []
        self.said: list[tuple[int, str]] = []

    def poll(self) -> list[str]:
        now = self.clock.now_ns()
        out = []
        while self._script and self._script[0][0] <= now:
            out.append(self._script.pop(0)[1])
        for w in out:
            self.said.append((now, w))
        return out

    def prompt(self, text: str) -> None:
        now = self.clock.now_ns()
        self.prompts.append((now, text))
        if self.auto_ack_ns is None:
            return
        word = None
        if "'go'" in text and self.auto_go is not None:
            word = self.auto_go.pop(0) if self.auto_go else "go"
        elif "'ack'" in text:
            word = "ack"
        if word:
            self._script.append((now + self.auto_ack_ns, word))
            self._script.sort(key=lambda x: x[0])


class StdinOperator(Operator):
    """Lines typed on stdin, read by a daemon thread (non-blocking for the runner).

    The prompt text and the list of commands go to ``out`` (stderr by default,
    so the status display on stdout stays readable when piped).
    """

    HELP = ("operator commands: pause | resume | skip | abort | ack | go | stop | note TEXT "
            "(Enter after each; Ctrl-C = SAFE now)")

    def __init__(self, stream: IO[str] | None = None, out: IO[str] | None = None):
        self._in = stream if stream is not None else sys.stdin
        self._out = out if out is not None else sys.stderr
        self._q: queue.Queue[str] = queue.Queue()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._read, name="whirl-operator-stdin", daemon=True)
        self._thread.start()
        print(self.HELP, file=self._out, flush=True)

    def _read(self) -> None:
        while not self._stop.is_set():
            try:
                line = self._in.readline()
            except (OSError, ValueError):       # stdin closed under us
                return
            if not line:
                return                           # EOF: no more operator input
            word = line.strip()
            if word:
                self._q.put(word)

    def poll(self) -> list[str]:
        out = []
        while True:
            try:
                out.append(self._q.get_nowait())
            except queue.Empty:
                return out

    def prompt(self, text: str) -> None:
        print(f"\n>>> {text}", file=self._out, flush=True)

    def close(self) -> None:
        self._stop.set()
