"""The operator's console: a status display that fits in 120 columns, and the events that matter.

On a terminal the status is three lines updated in place (``rich``), the events
scrolling above them::

    ACQUIRE    step 5/13   t  412.3 s   V  9.02 / 9.00 m/s   2001 rpm   duty 41.3 %   acc rms 0.84 rad/s2
    backward 1.912 Hz  zeta 0.95±0.05 %  pred 1.905 Hz 0.91 % | forward 3.631 Hz  zeta 2.10±0.12 %  pred 3.620 Hz 2.05 %
    V_crit predicted 11.40 m/s   extrapolated 11.28 [10.90, 11.70] m/s   margin +2.26 m/s (extrapolated governs)

On anything else (a pipe, a file, a CI log) it prints one plain line of at most
120 characters, at a lower rate::

    [ACQUIRE  ] step  5/13  V  9.02/ 9.00 m/s  2001 rpm  bw zeta 0.95±0.05 %  V_crit pred 11.40 ext 11.28  margin +2.26 ext

Numbers are what the step assessment says, with their uncertainty where it has
one. The margin shown is the one that governs: the smaller of the margins to the
predicted and to the extrapolated V_crit, named. In SAFE (and DONE) no margin is
shown: there is no flight point to protect. Steps are numbered from 1 here as
everywhere a person reads them (the plan's ``step_index`` is 0-based).

The display never stops the run: a console that goes away (a closed terminal, a
broken pipe) silences it.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import IO

from ..base.clock import NS_PER_S, Clock, MonotonicClock
from .events import Event, EventKind, EventLevel

__all__ = ["RunStatus", "StatusDisplay", "format_status", "status_lines", "governing_margin", "default_every_s",
           "WIDTH"]

#: Columns the status fits in.
WIDTH = 120
#: States without a flight point to protect: no margin is shown.
#: (nor while the tunnel comes down, SPIN_DOWN and STOPPING, nor before and around the tunnel steps: the
#: margin of a falling or a switched-off tunnel speed protects nothing)
_NO_MARGIN = frozenset({"SAFE", "UNSAFE_UNCONFIRMED", "DONE", "IDLE", "STOPPING", "SPIN_DOWN", "PREFLIGHT",
                        "CHECKLIST", "GROUND_TEST", "UPDATE_MODEL"})
#: Wall time between two in-place updates on a terminal [s] (simulated runs go faster than the eye).
_REFRESH_S = 0.25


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
    # added with issues 10, 11, 13 (the campaign)
    min_damping_ratio: float | None = None    # the plan's damping limit (the distance to it is shown)
    v_crit_predicted_interval_m_s: tuple | None = None   # 90 % interval of an updated prediction
    prediction_updated: bool = False          # the prediction was updated from the ground test
    phase: str = "tunnel"                     # the current step's phase: "ground" (tunnel off) | "tunnel"


def default_every_s(out, real_time: bool) -> float:
    """Status period on the run's clock [s]: 1 s (10 s simulated) on a terminal, updated in place;
    ten times less often as plain lines elsewhere (a log should not fill with status)."""
    isatty = getattr(out, "isatty", None)
    terminal = bool(isatty()) if callable(isatty) else False
    return (1.0 if real_time else 10.0) * (1 if terminal else 10)


def _f(x, fmt: str, none: str = "--") -> str:
    return none if x is None else format(x, fmt)


def _std(obj, *names):
    """The first of ``names`` that ``obj`` has and is not None (an uncertainty, where one exists)."""
    for n in names:
        v = getattr(obj, n, None)
        if v is not None:
            return v
    return None


def governing_margin(s: RunStatus) -> tuple[float, str] | None:
    """``(margin [m/s], "predicted"|"extrapolated")``: the smaller margin to V_crit, None without one."""
    if s.state in _NO_MARGIN or s.phase == "ground":
        return None
    v = s.v_m_s if s.v_m_s is not None else s.v_set_m_s
    if v is None:
        return None
    a = s.assessment
    cands = []
    if s.v_crit_predicted_m_s is not None:
        cands.append((s.v_crit_predicted_m_s - v, "predicted"))
    vce = None if a is None else a.v_crit_extrapolated_m_s
    if vce is not None:
        cands.append((vce - v, "extrapolated"))
    return min(cands) if cands else None


def _zeta(m) -> str:
    z = f"{100 * m.damping_ratio:.2f}"
    return z + (f"±{100 * m.damping_ratio_std:.2f}" if m.damping_ratio_std is not None else "") + " %"


_SHORT = {"backward": "bw", "forward": "fw"}


def _mode_text(name: str, m, s: RunStatus, a) -> str:
    if s.min_damping_ratio is None:         # no limit given: the long form
        p = f"{name} {m.frequency_hz:.3f} Hz  zeta {_zeta(m)}"
        if m.predicted_frequency_hz is not None and m.predicted_damping_ratio is not None:
            p += f"  pred {m.predicted_frequency_hz:.3f} Hz {100 * m.predicted_damping_ratio:.2f} %"
        return p
    p = f"{_SHORT.get(name, name)} {m.frequency_hz:.3f} Hz {_zeta(m)}"
    if getattr(a, "phase", "tunnel") == "tunnel":
        p += f" (lim {100 * (m.damping_ratio - s.min_damping_ratio):+.2f})"
    if m.predicted_frequency_hz is not None and m.predicted_damping_ratio is not None:
        p += f" pred {m.predicted_frequency_hz:.3f}/{100 * m.predicted_damping_ratio:.2f} %"
    return p


def status_lines(s: RunStatus) -> list[str]:
    """The three lines of the terminal display (each at most :data:`WIDTH` characters): the state; each
    whirl mode's damping with its std (and its distance to the plan's limit, in %) from the step named;
    V_crit predicted (with its interval once updated) and extrapolated, and the governing margin. A model
    mismatch (``analysis.mismatch``: more than 3 std of the difference, and material) ends the first line."""
    step = f"{s.step_index + 1}/{s.n_steps}" if s.step_index >= 0 else f"-/{s.n_steps}"
    a = s.assessment
    l1 = (f"{s.state:<10} step {step:<6} t {s.t_ns / NS_PER_S:8.1f} s   V {_f(s.v_m_s, '5.2f')} / "
          f"{_f(s.v_set_m_s, '5.2f')} m/s   {_f(s.rpm, '5.0f')} rpm   duty {s.duty_percent:4.1f} %   "
          f"acc rms {_f(s.accel_rms, '.2f')} rad/s2")
    if a is not None and getattr(a, "mismatch", False):
        l1 = _fit(l1)[: WIDTH - 16] + "  MODEL MISMATCH"
    parts = []
    for name in ("backward", "forward"):
        m = None if a is None else a.mode(name)
        parts.append(f"{name} --" if m is None else _mode_text(name, m, s, a))
    l2 = " | ".join(parts) if a is not None else "no step assessed yet"
    if a is not None and s.min_damping_ratio is not None:
        l2 = f"step {a.step_index + 1}: " + l2
    if a is not None and a.error:
        l2 = f"step {a.step_index + 1}: " + " ".join(a.error.split())
    g = governing_margin(s)
    margin = "" if g is None else f"margin {g[0]:+.2f} m/s ({g[1]} governs)"
    l3 = "   ".join(x for x in (f"V_crit predicted {_f(s.v_crit_predicted_m_s, '.2f')}" + _pred_interval(s)
                                + " m/s", _extrap(a, " "), margin) if x)
    if len(l3) > WIDTH:                     # the margin always stays
        l3 = "  ".join(x for x in (f"V_crit pred {_f(s.v_crit_predicted_m_s, '.2f')}" + _pred_interval(s),
                                   _extrap(a, " ").replace("extrapolated", "ext"),
                                   "" if g is None else f"margin {g[0]:+.2f} ({g[1][:4]})") if x)
    return [_fit(x) for x in (l1, l2, l3)]


def _pred_interval(s: RunStatus) -> str:
    iv = s.v_crit_predicted_interval_m_s
    if not s.prediction_updated:
        return ""
    return " [updated]" if not iv else f" [{_f(iv[0], '.2f')}, {_f(iv[1], '.2f')}] updated"


def _extrap(a, sep: str) -> str:
    vce = None if a is None else a.v_crit_extrapolated_m_s
    txt = f"extrapolated{sep}{_f(vce, '.2f')}"
    std = None if a is None else _std(a, "v_crit_extrapolated_std_m_s")
    if vce is not None and std is not None:
        txt += f" ± {std:.2f}"
    iv = None if a is None else a.v_crit_interval_m_s
    if vce is not None and iv:
        txt += f" [{_f(iv[0], '.2f')}, {_f(iv[1], '.2f')}]"
    above = None if a is None else a.v_crit_above_m_s
    if above is not None:                   # no crossing in range: what the steps exclude
        txt = f"extrapolated{sep}> {above:.2f}"
    return txt + " m/s"


def _fit(line: str) -> str:
    return line if len(line) <= WIDTH else line[: WIDTH - 1] + "…"


def format_status(s: RunStatus) -> str:
    """The plain status line (at most :data:`WIDTH` characters; see the module docstring): state, step,
    tunnel and rotor speed, the backward (critical) mode's damping, V_crit and the governing margin."""
    step = f"{s.step_index + 1:2d}/{s.n_steps}" if s.step_index >= 0 else f"--/{s.n_steps}"
    head = (f"[{s.state:<9}] step {step}  V {_f(s.v_m_s, '5.2f')}/{_f(s.v_set_m_s, '5.2f')} m/s  "
            f"{_f(s.rpm, '4.0f')} rpm")
    a = s.assessment
    m = None if a is None else a.mode("backward")
    zeta = "" if m is None else (f"  bw zeta {100 * m.damping_ratio:.2f}"
                                 + (f"±{100 * m.damping_ratio_std:.2f}" if m.damping_ratio_std is not None else "")
                                 + " %")
    vce = None if a is None else a.v_crit_extrapolated_m_s
    above = None if a is None else a.v_crit_above_m_s
    ext = f">{above:.2f}" if above is not None else _f(vce, '.2f')
    vc = f"  V_crit pred {_f(s.v_crit_predicted_m_s, '.2f')} ext {ext}"
    g = governing_margin(s)
    margin = "" if g is None else f"  margin {g[0]:+.2f} {g[1][:3]}"
    line = head + zeta + vc + margin
    if len(line) > WIDTH:                       # the damping goes first: the margin always stays
        line = head + vc + margin
    if a is not None and getattr(a, "mismatch", False) and len(line) + 10 <= WIDTH:
        line += "  MISMATCH"                    # (else the step's WARNING event has said it)
    return _fit(line)


class StatusDisplay:
    """The status every ``every_s`` of run time and the important events as they come.

    Parameters
    ----------
    out : text stream (stdout by default)
    every_s : float
        Period of the status on the run's clock [s] (0: never). On a terminal the display is
        updated in place (at most 4 times a wall second); elsewhere one plain line is printed.
    verbose : bool
        Also print commands and info events.
    terminal : bool, optional
        Update in place (default: when ``out`` is a terminal).
    wall : Clock, optional
        The wall clock that limits the terminal's refresh rate.
    """

    _SHOWN = {EventKind.TRANSITION, EventKind.INTERLOCK, EventKind.OPERATOR, EventKind.PROMPT,
              EventKind.ASSESSMENT, EventKind.DECISION, EventKind.DEVICE}

    def __init__(self, out: IO[str] | None = None, every_s: float = 1.0, verbose: bool = False,
                 terminal: bool | None = None, wall: Clock | None = None):
        self.out = out if out is not None else sys.stdout
        self.every_ns = int(round(every_s * NS_PER_S))
        self.verbose = verbose
        self.wall = wall if wall is not None else MonotonicClock()
        if terminal is None:
            isatty = getattr(self.out, "isatty", None)
            terminal = bool(isatty()) if callable(isatty) else False
        self.terminal = terminal
        self._live = None
        self._last_ns: int | None = None
        self._last_wall = -(1 << 62)
        self._pending: RunStatus | None = None
        self.lines = 0
        self.broken = False

    # -- output that never raises into the run -------------------------------------------------
    def _guard(self, fn, *args) -> None:
        if self.broken:
            return
        try:
            fn(*args)
        except (OSError, ValueError):          # a closed terminal, a broken pipe, a closed file
            self.broken = True

    def _print(self, text: str, style: str | None = None) -> None:
        def _do():
            if self._live is not None:
                self._live.console.print(text, style=style, markup=False, highlight=False, soft_wrap=True)
            else:
                print(text, file=self.out, flush=True)
            self.lines += 1
        self._guard(_do)

    def _show(self, status: RunStatus) -> None:
        def _do():
            from rich.text import Text

            text = Text("\n".join(status_lines(status)), no_wrap=True, overflow="ellipsis")
            text.stylize("bold", 0, 10)
            if self._live is None:
                from rich.console import Console
                from rich.live import Live

                console = Console(file=self.out, width=WIDTH, highlight=False)
                self._live = Live(text, console=console, auto_refresh=False, transient=False)
                self._live.start()
            self._live.update(text, refresh=True)
        self._guard(_do)

    # -- the sink's methods --------------------------------------------------------------------
    def on_event(self, e: Event) -> None:
        if e.kind in self._SHOWN or e.level >= EventLevel.WARNING or self.verbose:
            style = "bold red" if e.level >= EventLevel.ERROR else ("yellow" if e.level >= EventLevel.WARNING else None)
            self._print(str(e), style)

    def update(self, status: RunStatus, force: bool = False) -> None:
        if self.every_ns <= 0 and not force:
            return
        due = force or self._last_ns is None or status.t_ns - self._last_ns >= self.every_ns
        if not self.terminal:
            if due:
                self._last_ns = status.t_ns
                self._print(format_status(status))
            return
        if due:
            self._last_ns = status.t_ns
            self._pending = status
        wall = self.wall.now_ns()
        if self._pending is not None and (force or wall - self._last_wall >= _REFRESH_S * NS_PER_S):
            self._last_wall = wall
            self._show(self._pending)
            self._pending = None

    def message(self, text: str) -> None:
        self._print(text)

    def close(self) -> None:
        """Leave the last status on the terminal (its final state). Safe to call twice."""
        if self._pending is not None:
            self._show(self._pending)
            self._pending = None
        if self._live is not None:
            live, self._live = self._live, None
            self._guard(live.stop)
