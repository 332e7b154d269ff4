"""The operator's status display: one status line at a fixed period, and the events that matter.

The line shows: state, step, tunnel speed measured / set, rpm, duty,
acceleration RMS, the last identified frequency and damping of the backward
and forward whirl modes against the prediction, the extrapolated V_crit and
the margin to it::

    [ACQUIRE  ] step  5/13  V  9.02/ 9.00 m/s   2001 rpm  duty 41.3 %  acc 0.84 rad/s2 |
      bw 1.912 Hz 0.95 % (pred 1.905 Hz 0.91 %)  fw 3.631 Hz 2.10 % (pred 3.620 Hz 2.05 %) |
      V_crit pred 11.40 extrap 11.28 m/s  margin 2.26 m/s
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import IO

from ..base.clock import NS_PER_S
from .events import Event, EventKind, EventLevel

__all__ = ["RunStatus", "StatusDisplay", "format_status"]


@dataclass(frozen=True)
class RunStatus:
    t_ns: int
    state: str
    step_index: int
    n_steps: int
    v_m_s: float | None
    v_set_m_s: float | None
    rpm: float | None
    duty_percent: float
    accel_rms: float | None
    assessment: object | None = None          # the newest Assessment
    v_crit_predicted_m_s: float | None = None


def _f(x, fmt: str, none: str = "--") -> str:
    return none if x is None else format(x, fmt)


def format_status(s: RunStatus) -> str:
    """The status line (see the module docstring)."""
    step = f"{s.step_index + 1:2d}/{s.n_steps}" if s.step_index >= 0 else f"--/{s.n_steps}"
    line = (f"[{s.state:<9}] step {step}  V {_f(s.v_m_s, '5.2f')}/{_f(s.v_set_m_s, '5.2f')} m/s  "
            f"{_f(s.rpm, '5.0f')} rpm  duty {s.duty_percent:4.1f} %  acc {_f(s.accel_rms, '.2f')} rad/s2")
    a = s.assessment
    parts = []
    if a is not None:
        for name, tag in (("backward", "bw"), ("forward", "fw")):
            m = a.mode(name)
            if m is None:
                parts.append(f"{tag} --")
                continue
            p = f"{tag} {m.frequency_hz:.3f} Hz {100 * m.damping_ratio:.2f} %"
            if m.predicted_frequency_hz is not None:
                p += f" (pred {m.predicted_frequency_hz:.3f} Hz {100 * m.predicted_damping_ratio:.2f} %)"
            parts.append(p)
    vc_e = None if a is None else a.v_crit_extrapolated_m_s
    vc = f"V_crit pred {_f(s.v_crit_predicted_m_s, '.2f')} extrap {_f(vc_e, '.2f')} m/s"
    ref = vc_e if vc_e is not None else s.v_crit_predicted_m_s
    if ref is not None and s.v_m_s is not None:
        vc += f"  margin {ref - s.v_m_s:+.2f} m/s"
    return line + (" | " + "  ".join(parts) if parts else "") + " | " + vc


class StatusDisplay:
    """Print the status line every ``every_s`` of run time and the important events as they come.

    Parameters
    ----------
    out : text stream (stdout by default)
    every_s : float
        Period of the status line on the run's clock [s] (0: never).
    verbose : bool
        Also print commands and info events.
    """

    _SHOWN = {EventKind.TRANSITION, EventKind.INTERLOCK, EventKind.OPERATOR, EventKind.PROMPT,
              EventKind.ASSESSMENT, EventKind.DECISION, EventKind.DEVICE}

    def __init__(self, out: IO[str] | None = None, every_s: float = 1.0, verbose: bool = False):
        self.out = out if out is not None else sys.stdout
        self.every_ns = int(round(every_s * NS_PER_S))
        self.verbose = verbose
        self._last_ns: int | None = None
        self.lines = 0

    def _print(self, text: str) -> None:
        print(text, file=self.out, flush=True)
        self.lines += 1

    def on_event(self, e: Event) -> None:
        if e.kind in self._SHOWN or e.level >= EventLevel.WARNING or self.verbose:
            self._print(str(e))

    def update(self, status: RunStatus, force: bool = False) -> None:
        if self.every_ns <= 0 and not force:
            return
        if force or self._last_ns is None or status.t_ns - self._last_ns >= self.every_ns:
            self._last_ns = status.t_ns
            self._print(format_status(status))

    def message(self, text: str) -> None:
        self._print(text)
