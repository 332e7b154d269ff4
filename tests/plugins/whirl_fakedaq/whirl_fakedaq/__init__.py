"""``fakedaq://``: a fake analog DAQ board reading single-axis accelerometers, for whirl-rig.

URL ``fakedaq://<device>/<channels>?mv_per_g=1000&range_v=10&bits=16``: the board's analog inputs
``ai0 ...`` read, in the order of the rig file's ``devices.accel.nodes``, each node's vertical
(pitch) and lateral (yaw) accelerometer: two channels per node. Each sensor is an analog MEMS
accelerometer (DC response, ``mv_per_g`` [mV/g], default 1000, about mid-scale), digitised with ``bits`` over
+-``range_v`` [V]. The driver turns the codes back into accelerations and the pylon's pitch and
yaw angular accelerations with whirl-rig's own geometry fit (``AccelGeometry``), time-stamped by
the board's sample clock.

The board has a simulated-device mode (``RUNS_ON_TWIN``): given whirl-rig's digital twin it
samples the twin's sensors, so a rehearsal (``whirl run --backend sim``) goes through this code.
Without the twin (``--backend hardware``) there is no real board behind it: opening fails.
"""

from __future__ import annotations

import numpy as np

from whirlrig.base.errors import DeviceInitError
from whirlrig.base.samples import SampleBatch
from whirlrig.drivers.accel import G0, AccelGeometry, nodes_from_cfg
from whirlrig.drivers.base import DriverBase, cfg_get

__all__ = ["FakeDaqAccelerometers"]

_U32 = 1 << 32
_AXES = {"x": 0, "y": 1, "z": 2}


class FakeDaqAccelerometers(DriverBase):
    """Pitch and yaw angular accelerations from a fake DAQ board (module docstring)."""

    kind = "accel"
    CHANNEL = "accel"
    URL_PARAMS = frozenset({"mv_per_g", "range_v", "bits"})
    #: whirl-rig keeps this URL in simulated runs and hands the driver its digital twin
    RUNS_ON_TWIN = True

    def __init__(self, name, url, cfg, clock, twin=None):
        super().__init__(name, url, cfg, clock, twin)
        self.nodes = nodes_from_cfg(cfg, self.name)
        self.volts_per_g = self.url.get_float("mv_per_g", 1000.0) / 1000.0
        self.range_v = self.url.get_float("range_v", 10.0)
        self.lsb_v = 2.0 * self.range_v / 2 ** self.url.get_int("bits", 16)
        self.iz, self.iy = _AXES[cfg_get(cfg, "pitch_axis", "z")], _AXES[cfg_get(cfg, "yaw_axis", "y")]
        self.geometry = AccelGeometry([n.position_m for n in self.nodes], cfg_get(cfg, "fit", "rotation_translation"),
                                      cfg_get(cfg, "pitch_axis", "z"), cfg_get(cfg, "yaw_axis", "y"),
                                      float(cfg_get(cfg, "gravity_m_s2", 9.81)))
        self.names = ("pitch_acc_rad_s2", "yaw_acc_rad_s2") + tuple(f"ai{i}_m_s2" for i in range(2 * len(self.nodes)))
        self._offset_ns = None
        self._wraps = 0
        self._last_us = None

    def channels(self) -> tuple:
        return self.names

    def _open_internal(self) -> None:
        if self.twin is None:
            raise DeviceInitError(self.name, f"{self.url.text}: no DAQ board here (this fake board only has its "
                                             "simulated-device mode: run on the digital twin, --backend sim)")
        self.twin.take_accel()                       # a fresh stream, as after starting a DAQ task

    # -- the board: the twin's sensors sampled as voltages, digitised -------------------------------
    def _read_codes(self):
        idx, raw, _status = self.twin.take_accel()
        if idx.size == 0:
            return idx, np.zeros(0), np.zeros((0, 2 * len(self.nodes)), np.int64)
        acc = np.stack([tn.to_m_s2(raw[:, j, :]) for j, tn in enumerate(self.twin.nodes)], axis=1)   # (n, k, 3)
        volts = acc[:, :, [self.iz, self.iy]].reshape(len(idx), -1) / G0 * self.volts_per_g
        codes = np.rint(volts / self.lsb_v).astype(np.int64)
        full = int(round(self.range_v / self.lsb_v))
        clipped = np.abs(codes) >= full
        if clipped.any():
            self._count("adc_clipped", int(np.count_nonzero(clipped)))
        return idx, self.twin.accel_time_us(idx), np.clip(codes, -full, full - 1)

    # -- the driver: codes -> accelerations -> pitch and yaw ---------------------------------------
    def _device_ns(self, t_us: np.ndarray) -> np.ndarray:
        t = np.asarray(t_us, np.int64)
        last = self._last_us if self._last_us is not None else int(t[0])
        wraps = self._wraps + np.cumsum(np.diff(np.concatenate([[last], t])) < -(_U32 // 2)) * _U32
        self._wraps, self._last_us = int(wraps[-1]), int(t[-1])
        return (t + wraps) * 1000

    def _poll(self) -> list:
        idx, t_us, codes = self._read_codes()
        if idx.size == 0:
            return []
        a = codes * (self.lsb_v / self.volts_per_g * G0)                  # (n, 2k) [m/s2]
        xyz = np.zeros((len(idx), len(self.nodes), 3))
        xyz[:, :, self.iz] = a[:, 0::2]
        xyz[:, :, self.iy] = a[:, 1::2]
        t_ns = self._device_ns(t_us)
        if self._offset_ns is None:
            self._offset_ns = self.clock.now_ns() - int(t_ns[-1])
        t_ns = t_ns + self._offset_ns
        self._count("frames_ok", int(idx.size))
        self._last_rx_ns = int(t_ns[-1])
        values = np.concatenate([self.geometry.angular(xyz), a], axis=1)
        return [SampleBatch(self.CHANNEL, t_ns, values, idx.astype(np.int64), self.names)]
