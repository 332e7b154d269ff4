"""``manual://`` tunnel: the operator sets the speed; the pitot (or the operator) measures it.

``set_speed(v)`` prompts the operator through an injectable ``prompt(text) -> str``
(default :func:`input`; tests pass a function). The measured speed comes from
the rig file's ``pitot_url`` (a ``sim://`` or ``serial://`` tunnel device whose
pitot is read but whose setpoint is never sent); without one, the operator is
asked for the speed shown by the tunnel's display after each setpoint.
``wait_settled()`` then waits until the measured speed settled within tolerance,
re-prompting the operator every ``reprompt_s`` if it did not.

URL parameters: ``reprompt_s`` (default 60).
"""

from __future__ import annotations

from typing import Callable

from ...base.errors import DeviceInitError, DeviceTimeout
from ..tunnel import TunnelDriver

__all__ = ["ManualTunnel"]


class ManualTunnel(TunnelDriver):
    URL_PARAMS = frozenset({"reprompt_s"})

    def __init__(self, name, url, cfg, clock, twin=None, prompt: Callable[[str], str] | None = None):
        super().__init__(name, url, cfg, clock, twin)
        self.prompt = prompt if prompt is not None else input
        self.reprompt_s = self.url.get_float("reprompt_s", 60.0)
        self.pitot = None
        self._typed: list[tuple[int, float]] = []

    def _open_internal(self) -> None:
        pitot_url = self.cfg.get("pitot_url") if self.cfg is not None else None
        if pitot_url:
            from ..registry import open_device

            if pitot_url.split("://", 1)[0] == "manual":
                raise DeviceInitError(self.name, "pitot_url cannot be manual:// itself")
            self.pitot = open_device("tunnel", pitot_url, self.cfg, self.clock, self.twin, name=f"{self.name}.pitot")

    def _close_internal(self) -> None:
        if self.pitot is not None:
            self.pitot.close()
            self.pitot = None

    def _send_setpoint(self, v_m_s: float) -> None:
        what = "stop the tunnel" if v_m_s == 0 else f"set the tunnel speed to {v_m_s:.2f} m/s"
        self.prompt(f"[{self.name}] Please {what}, then press Enter: ")
        if self.pitot is None:
            self._ask_speed()

    def _ask_speed(self) -> None:
        for _ in range(3):
            text = self.prompt(f"[{self.name}] Speed shown by the tunnel's display [m/s]: ").strip()
            try:
                v = float(text)
            except ValueError:
                continue
            if v >= 0:
                # the typed speed stands for a pitot reading taken now
                self._typed.append((self.clock.now_ns(), self._dp_of(v)))
                return
        raise DeviceTimeout(self.name, "no valid speed typed by the operator after 3 attempts")

    def _dp_of(self, v: float) -> float:
        return 0.5 * self.pitot_coefficient * self.density_kg_m3 * v * v

    def _read_dp(self):
        if self.pitot is not None:
            return self.pitot._read_dp()
        out, self._typed = self._typed, []
        return out

    def _settled(self) -> bool:
        if self.pitot is None:
            # the operator confirmed the speed: settled as soon as it is within tolerance
            return bool(self._window) and abs(self._window[-1][1] - self._setpoint) <= self.settle_tolerance
        return super()._settled()

    def wait_settled(self, tolerance_m_s=None, hold_s=None, timeout_s=None, step_s=None):
        limit = self.settle_timeout_s if timeout_s is None else float(timeout_s)
        t_end = self.clock.now_ns() + int(limit * 1e9)
        while True:
            chunk = min(self.reprompt_s, max((t_end - self.clock.now_ns()) / 1e9, 0.0))
            try:
                return super().wait_settled(tolerance_m_s, hold_s, chunk, step_s)
            except DeviceTimeout:
                if self.clock.now_ns() >= t_end:
                    raise
                # not there yet: ask again (the operator may have missed the first prompt)
                self._send_setpoint(self._setpoint)
