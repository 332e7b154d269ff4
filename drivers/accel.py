"""Accelerometers on the motor support, on a CAN bus (docs/protocols.md, "Accelerometer CAN frames").

Frames (classic CAN 2.0A, 11-bit ids, 8 data bytes, little endian)
--------------------------------------------------------------------
* data frame, id ``0x100 + node`` (node 1..63), one sample of one sensor::

      byte 0     sample counter, 8 bit (wraps at 256)
      byte 1     status bits: 0x01 over-range, 0x02 sensor fault, 0x04 FIFO overflow,
                 0x08 not synchronised
      bytes 2-7  x, y, z as int16 [LSB]

* time frame, id ``0x180 + node``, sent before the data frame of every
  ``time_frame_every``-th sample::

      bytes 0-3  the node's microsecond clock (uint32) at that sample
      bytes 4-7  the full sample index (uint32) of that sample

The sensors sample in lock-step (one sample clock for all nodes), so samples with
the same index from all nodes form one row. The 8-bit counter gives the index
between time frames; a counter gap is counted as lost samples; a time frame
re-anchors both the index (gaps longer than 255 samples) and the time base.
Sample time = t(anchor) + (index - index(anchor)) x period, with the period
measured between successive time frames (the node's own clock, never host
receive times).

Calibration and geometry (docs/protocols.md, "Accelerometer geometry")
----------------------------------------------------------------------
Raw counts to specific force: ``a = sign * (raw - offset) / sensitivity * g0`` per
sensor axis, ``g0 = 9.80665 m/s2`` (sensitivity in LSB/g). The sensor axis
``pitch_axis`` reads the rig's vertical z1 (up), ``yaw_axis`` the lateral y1.
Sensor i sits on the pylon axis at ``position_m`` r_i ahead of the pivot. For
small rotations about the pivot (the model's frame, predictions/rigid.py:
u_z = r theta, u_y = -r psi)::

    a_z,i = c_z + r_i theta''        a_y,i = c_y - r_i psi''

``fit: rotation_translation`` (2+ sensors) fits the line c + r alpha by least
squares, which removes gravity, the static tilt and any common translation of
the support; ``fit: rotation`` (1+ sensors) assumes a fixed pivot and removes
``gravity_m_s2`` from the vertical axis: alpha = sum r_i a_i / sum r_i^2.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from ..base.clock import Clock
from ..base.errors import DeviceInitError, DeviceTimeout
from ..base.samples import SampleBatch
from .base import DriverBase, cfg_get

__all__ = [
    "DATA_ID_BASE", "TIME_ID_BASE", "MAX_NODE", "G0", "STATUS_BITS",
    "FrameBlock", "encode_data_frame", "encode_time_frame", "NodeCalibration", "AccelGeometry",
    "AccelAssembler", "AccelDriver", "nodes_from_cfg", "channel_names",
]

DATA_ID_BASE = 0x100
TIME_ID_BASE = 0x180
MAX_NODE = 0x3F
G0 = 9.80665
ST_OVERRANGE, ST_FAULT, ST_FIFO, ST_UNSYNC = 0x01, 0x02, 0x04, 0x08
STATUS_BITS = {ST_OVERRANGE: "over_range", ST_FAULT: "sensor_fault", ST_FIFO: "fifo_overflow", ST_UNSYNC: "not_synchronised"}
_AXES = {"x": 0, "y": 1, "z": 2}


@dataclass(frozen=True)
class FrameBlock:
    """CAN frames in arrival order: ids (n,), data (n, 8) uint8, dlc (n,)."""

    ids: np.ndarray
    data: np.ndarray
    dlc: np.ndarray

    def __len__(self) -> int:
        return int(self.ids.shape[0])

    @staticmethod
    def empty() -> "FrameBlock":
        return FrameBlock(np.zeros(0, np.int64), np.zeros((0, 8), np.uint8), np.zeros(0, np.int64))

    @staticmethod
    def from_frames(frames: Sequence[tuple[int, bytes]]) -> "FrameBlock":
        """From (arbitration id, payload) pairs; payloads shorter than 8 bytes keep their dlc."""
        n = len(frames)
        ids = np.empty(n, np.int64)
        dlc = np.empty(n, np.int64)
        data = np.zeros((n, 8), np.uint8)
        for i, (aid, payload) in enumerate(frames):
            b = bytes(payload)[:8]
            ids[i] = aid
            dlc[i] = len(bytes(payload))
            data[i, : len(b)] = np.frombuffer(b, np.uint8)
        return FrameBlock(ids, data, dlc)


def encode_data_frame(node: int, counter: int, status: int, raw_xyz) -> tuple[int, bytes]:
    """(arbitration id, 8 bytes) of one data frame."""
    if not 1 <= node <= MAX_NODE:
        raise ValueError(f"node id must be 1-{MAX_NODE}, got {node}")
    x, y, z = (int(v) for v in raw_xyz)
    return DATA_ID_BASE + node, struct.pack("<BBhhh", counter & 0xFF, status & 0xFF, x, y, z)


def encode_time_frame(node: int, index: int, t_us: int) -> tuple[int, bytes]:
    """(arbitration id, 8 bytes) of one time frame."""
    if not 1 <= node <= MAX_NODE:
        raise ValueError(f"node id must be 1-{MAX_NODE}, got {node}")
    return TIME_ID_BASE + node, struct.pack("<II", t_us & 0xFFFFFFFF, index & 0xFFFFFFFF)


@dataclass(frozen=True)
class NodeCalibration:
    """One sensor: node id, position r on the pylon axis ahead of the pivot [m], calibration."""

    node_id: int
    position_m: float
    sensitivity_lsb_per_g: float = 8192.0
    offset_lsb: tuple = (0.0, 0.0, 0.0)
    axis_signs: tuple = (1.0, 1.0, 1.0)

    def to_m_s2(self, raw: np.ndarray) -> np.ndarray:
        """Raw counts (n, 3) -> specific force (n, 3) in the sensor's axes, signs applied [m/s2]."""
        off = np.asarray(self.offset_lsb, float)
        sg = np.asarray(self.axis_signs, float)
        return sg * (np.asarray(raw, float) - off) * (G0 / self.sensitivity_lsb_per_g)

    def to_raw(self, a_m_s2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Inverse of :meth:`to_m_s2` for the simulator: counts (int16, clipped) and over-range flags."""
        sg = np.asarray(self.axis_signs, float)
        raw = np.rint(np.asarray(a_m_s2, float) * sg * (self.sensitivity_lsb_per_g / G0) + np.asarray(self.offset_lsb, float))
        over = np.any((raw > 32767) | (raw < -32768), axis=-1)
        return np.clip(raw, -32768, 32767).astype(np.int16), over


def nodes_from_cfg(cfg: Mapping | None, device: str = "accel") -> list[NodeCalibration]:
    nodes = cfg_get(cfg, "nodes", None)
    if not nodes:
        raise DeviceInitError(device, "no accelerometer nodes configured (devices.accel.nodes)")
    out = []
    for n in nodes:
        out.append(NodeCalibration(int(n["node_id"]), float(n["position_m"]),
                                   float(cfg_get(n, "sensitivity_lsb_per_g", 8192.0)),
                                   tuple(float(v) for v in cfg_get(n, "offset_lsb", (0.0, 0.0, 0.0))),
                                   tuple(float(v) for v in cfg_get(n, "axis_signs", (1.0, 1.0, 1.0)))))
    ids = [n.node_id for n in out]
    if len(set(ids)) != len(ids):
        raise DeviceInitError(device, f"node ids must be unique, got {ids}")
    return out


def channel_names(nodes: Sequence[NodeCalibration]) -> tuple[str, ...]:
    names = ["pitch_acc_rad_s2", "yaw_acc_rad_s2"]
    for n in nodes:
        names += [f"node{n.node_id}_{ax}_m_s2" for ax in ("x", "y", "z")]
    return tuple(names)


class AccelGeometry:
    """Pitch and yaw angular accelerations from the sensors' accelerations (module docstring).

    Parameters
    ----------
    positions_m : r_i of the sensors ahead of the pivot [m]
    fit : ``rotation_translation`` (needs 2 distinct positions) or ``rotation``
    pitch_axis, yaw_axis : sensor axis reading the rig's vertical and lateral directions
    gravity_m_s2 : removed from the vertical axis by ``fit: rotation``
    """

    def __init__(self, positions_m: Sequence[float], fit: str = "rotation_translation",
                 pitch_axis: str = "z", yaw_axis: str = "y", gravity_m_s2: float = 9.81):
        r = np.asarray(positions_m, float)
        if fit not in ("rotation_translation", "rotation"):
            raise ValueError(f"fit must be 'rotation_translation' or 'rotation', got {fit!r}")
        if pitch_axis not in _AXES or yaw_axis not in _AXES or pitch_axis == yaw_axis:
            raise ValueError(f"pitch_axis and yaw_axis must be two different of x, y, z; got {pitch_axis}, {yaw_axis}")
        if fit == "rotation_translation":
            if np.ptp(r) <= 0.0:
                raise ValueError("fit 'rotation_translation' needs sensors at two different positions")
            w = (r - r.mean()) / np.sum((r - r.mean()) ** 2)
        else:
            if np.any(r <= 0):
                raise ValueError("fit 'rotation' needs sensors ahead of the pivot (position_m > 0)")
            w = r / np.sum(r**2)
        self.weights = w
        self.fit = fit
        self.iz = _AXES[pitch_axis]
        self.iy = _AXES[yaw_axis]
        self.gravity = float(gravity_m_s2)

    def angular(self, acc: np.ndarray) -> np.ndarray:
        """acc (n, k, 3) sensor accelerations [m/s2] -> (n, 2) pitch, yaw angular accelerations [rad/s2]."""
        az = acc[:, :, self.iz]
        ay = acc[:, :, self.iy]
        if self.fit == "rotation":
            az = az - self.gravity
        theta_dd = az @ self.weights
        psi_dd = -(ay @ self.weights)
        return np.stack([theta_dd, psi_dd], axis=1)


class _NodeState:
    __slots__ = ("synced", "last_counter", "last_idx", "ref_idx", "ref_t_us", "period_us", "t_wrap", "t_last_raw",
                 "p_idx", "p_acc", "p_status", "last_heard_ns", "silent")

    def __init__(self, period_us: float):
        self.synced = False
        self.last_counter = 0
        self.last_idx = -1
        self.ref_idx = 0
        self.ref_t_us = 0
        self.period_us = period_us
        self.t_wrap = 0
        self.t_last_raw = None
        self.p_idx: list = []
        self.p_acc: list = []
        self.p_status: list = []
        self.last_heard_ns = None
        self.silent = False


class AccelAssembler:
    """Decode frames, unwrap counters, time-stamp and assemble rows across nodes (pure, no I/O).

    Counters in :attr:`counts`: ``frames_ok``, ``frames_bad`` (wrong length, duplicate or
    backward counter), ``duplicate_frames`` and ``backward_frames`` (a repeated counter, an
    older counter or sample index: dropped), ``lost_samples`` (counter gaps, per node),
    ``unsynced`` (data before the node's first time frame), ``incomplete_rows`` (a node
    missing at an index), ``foreign_frames`` (other ids on the bus), and one per status bit.
    """

    def __init__(self, nodes: Sequence[NodeCalibration], sample_rate_hz: float, lag_s: float = 0.2):
        self.nodes = list(nodes)
        self.index = {n.node_id: i for i, n in enumerate(self.nodes)}
        self.period_us = 1e6 / float(sample_rate_hz)
        self.state = [_NodeState(self.period_us) for _ in self.nodes]
        self.lag = max(int(lag_s * sample_rate_hz), 4)
        self.counts = {k: 0 for k in ("frames_ok", "frames_bad", "lost_samples", "unsynced", "incomplete_rows",
                                      "foreign_frames", "duplicate_frames", "backward_frames")}
        for name in STATUS_BITS.values():
            self.counts[name] = 0
        self._emitted_to = -1
        self._gain = np.array([np.asarray(n.axis_signs, float) * (G0 / n.sensitivity_lsb_per_g) for n in self.nodes])
        self._offset = np.array([np.asarray(n.offset_lsb, float) for n in self.nodes])

    def feed_rows(self, idx: np.ndarray, t_us_raw: np.ndarray, raw: np.ndarray, status: np.ndarray,
                  host_now_ns: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rows already aligned across nodes (the in-process simulator): index (n,), the first
        node's 32-bit microsecond time of each row (n,), counts (n, k, 3), status (n, k).
        Same counting and calibration as the frame path; returns what :meth:`emit` returns."""
        k = len(self.nodes)
        n = int(idx.shape[0])
        if n == 0:
            return np.zeros(0, np.int64), np.zeros(0), np.zeros((0, k, 3))
        st0 = self.state[0]
        prev = st0.last_idx if st0.synced else int(idx[0]) - 1
        gaps = np.diff(np.concatenate([[prev], idx])) - 1
        self.counts["lost_samples"] += int(np.sum(gaps[gaps > 0])) * k
        self.counts["frames_ok"] += n * k
        if status.any():
            for bit, name in STATUS_BITS.items():
                self.counts[name] += int(np.count_nonzero(status & bit))
        # device time, unwrapped (32-bit us wraps every 71.6 min)
        t = np.asarray(t_us_raw, np.int64)
        last = st0.t_last_raw if st0.t_last_raw is not None else int(t[0])
        steps = np.diff(np.concatenate([[last], t]))
        wraps = np.cumsum(steps < -(1 << 31)) * (1 << 32)
        t_unw = t + st0.t_wrap + wraps
        st0.t_wrap += int(wraps[-1])
        st0.t_last_raw = int(t[-1])
        for st in self.state:
            st.synced = True
            st.last_idx = int(idx[-1])
            st.last_counter = int(idx[-1]) & 0xFF
            if host_now_ns is not None:
                st.last_heard_ns = host_now_ns
                st.silent = False
        acc = (raw - self._offset) * self._gain
        self._emitted_to = int(idx[-1])
        return idx, t_unw.astype(float), acc

    def _t_unwrap(self, st: _NodeState, raw: int) -> int:
        if st.t_last_raw is not None and raw < st.t_last_raw and st.t_last_raw - raw > (1 << 31):
            st.t_wrap += 1 << 32
        st.t_last_raw = raw
        return raw + st.t_wrap

    def feed(self, block: FrameBlock, host_now_ns: int | None = None) -> None:
        if len(block) == 0:
            return
        ids = block.ids
        is_data = (ids >= DATA_ID_BASE + 1) & (ids <= DATA_ID_BASE + MAX_NODE)
        is_time = (ids >= TIME_ID_BASE + 1) & (ids <= TIME_ID_BASE + MAX_NODE)
        node_of = np.where(is_data, ids - DATA_ID_BASE, np.where(is_time, ids - TIME_ID_BASE, -1))
        known = np.isin(node_of, list(self.index))
        self.counts["foreign_frames"] += int(np.sum(~known))
        for node_id, j in self.index.items():
            sel = np.nonzero(node_of == node_id)[0]
            if sel.size:
                self._feed_node(j, sel, block, is_time, host_now_ns)

    def _feed_node(self, j: int, sel: np.ndarray, block: FrameBlock, is_time: np.ndarray, host_now_ns) -> None:
        st = self.state[j]
        cal = self.nodes[j]
        if host_now_ns is not None:
            st.last_heard_ns = host_now_ns
            st.silent = False
        good_len = block.dlc[sel] == 8
        self.counts["frames_bad"] += int(np.sum(~good_len))
        sel = sel[good_len]
        tmask = is_time[sel]
        # split the node's frames at its time frames
        cuts = np.nonzero(tmask)[0]
        start = 0
        for c in list(cuts) + [len(sel)]:
            if c > start:
                self._data_segment(st, cal, block.data[sel[start:c]])
            if c < len(sel):
                self._time_frame(st, block.data[sel[c]])
                self.counts["frames_ok"] += 1
            start = c + 1

    def _time_frame(self, st: _NodeState, payload: np.ndarray) -> None:
        t_raw, idx = struct.unpack("<II", payload.tobytes())
        if st.synced and idx <= st.last_idx:
            # the sample index went backwards (a stale or replayed time frame): counted, not followed,
            # so rows already emitted are never re-indexed (and silently dropped)
            self.counts["backward_frames"] += 1
            self.counts["frames_bad"] += 1
            return
        t_us = self._t_unwrap(st, t_raw)
        if st.synced:
            gap = idx - (st.last_idx + 1)
            if gap > 0:
                # more than the counter can tell (or the frames just before were lost)
                self.counts["lost_samples"] += gap
            if idx > st.ref_idx:
                meas = (t_us - st.ref_t_us) / (idx - st.ref_idx)
                if 0.5 * self.period_us < meas < 2.0 * self.period_us:
                    st.period_us = meas
        st.synced = True
        st.ref_idx, st.ref_t_us = idx, t_us
        st.last_idx = idx - 1
        st.last_counter = (idx - 1) & 0xFF

    def _data_segment(self, st: _NodeState, cal: NodeCalibration, data: np.ndarray) -> None:
        if not st.synced:
            self.counts["unsynced"] += int(data.shape[0])
            return
        c = data[:, 0].astype(np.int64)
        d = np.diff(np.concatenate([[st.last_counter], c])) % 256
        while np.any((d == 0) | (d > 128)):
            # a repeated counter is a duplicate, an older one (more than half the counter's range
            # back) a frame out of order: both counted as what they are and dropped, never read
            # as a 255-sample gap
            dup, back = d == 0, d > 128
            self.counts["duplicate_frames"] += int(np.sum(dup))
            self.counts["backward_frames"] += int(np.sum(back))
            self.counts["frames_bad"] += int(np.sum(dup | back))
            first = int(np.argmax(dup | back))        # drop the first offender, then look again
            data, c = np.delete(data, first, axis=0), np.delete(c, first)
            d = np.diff(np.concatenate([[st.last_counter], c])) % 256
        if c.size == 0:
            return
        self.counts["lost_samples"] += int(np.sum(d - 1))
        idx = st.last_idx + np.cumsum(d)
        st.last_idx = int(idx[-1])
        st.last_counter = int(c[-1])
        status = data[:, 1].astype(np.int64)
        for bit, name in STATUS_BITS.items():
            self.counts[name] += int(np.sum((status & bit) != 0))
        raw = np.ascontiguousarray(data[:, 2:8]).view("<i2").reshape(-1, 3)
        st.p_idx.append(idx)
        st.p_acc.append(cal.to_m_s2(raw))
        st.p_status.append(status)
        self.counts["frames_ok"] += int(c.size)

    def sample_time_us(self, j: int, idx: np.ndarray) -> np.ndarray:
        st = self.state[j]
        return st.ref_t_us + (idx - st.ref_idx) * st.period_us

    def emit(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Complete rows: index (n,), time in device us (n,) of the first node, accelerations (n, k, 3)."""
        k = len(self.nodes)
        for st in self.state:
            if len(st.p_idx) > 1:
                st.p_idx = [np.concatenate(st.p_idx)]
                st.p_acc = [np.concatenate(st.p_acc)]
                st.p_status = [np.concatenate(st.p_status)]
        if any(not st.p_idx for st in self.state):
            newest = max((st.last_idx for st in self.state), default=-1)
            self._prune(newest - self.lag)
            return np.zeros(0, np.int64), np.zeros(0), np.zeros((0, k, 3))
        limit = min(st.last_idx for st in self.state)
        newest = max(st.last_idx for st in self.state)
        limit = max(limit, newest - self.lag)
        common = None
        for st in self.state:
            i = st.p_idx[0]
            i = i[i <= limit]
            common = i if common is None else np.intersect1d(common, i, assume_unique=True)
        common = common[common > self._emitted_to]
        acc = np.empty((common.size, k, 3))
        for j, st in enumerate(self.state):
            i = st.p_idx[0]
            pos = np.searchsorted(i, common)
            acc[:, j, :] = st.p_acc[0][pos]
        # everything up to the limit is done, complete or not
        total_up_to = 0
        for st in self.state:
            total_up_to = max(total_up_to, int(np.sum(st.p_idx[0] <= limit)))
        self.counts["incomplete_rows"] += max(total_up_to - common.size, 0)
        self._prune(limit)
        if common.size:
            self._emitted_to = int(common[-1])
        t_us = self.sample_time_us(0, common)
        return common, t_us, acc

    def _prune(self, limit: int) -> None:
        for st in self.state:
            if st.p_idx:
                keep = st.p_idx[0] > limit
                st.p_idx = [st.p_idx[0][keep]]
                st.p_acc = [st.p_acc[0][keep]]
                st.p_status = [st.p_status[0][keep]]


class AccelDriver(DriverBase):
    """Accelerometers (:class:`~whirlrig.drivers.api.Accelerometers`).

    Configuration (``rig.devices.accel``): ``nodes`` (node_id, position_m,
    sensitivity_lsb_per_g, offset_lsb, axis_signs), ``sample_rate_hz``,
    ``pitch_axis``, ``yaw_axis``, ``fit``, ``gravity_m_s2``, ``time_frame_every``,
    ``timeout_s``.

    ``poll()`` returns one :class:`SampleBatch` ``accel`` with the names of
    :func:`channel_names`: pitch and yaw angular accelerations, then each node's
    x, y, z [m/s2]; ``seq`` is the sample index (gaps = lost rows). A node silent
    for ``timeout_s`` raises :class:`DeviceTimeout` once (then the stream resumes
    when it does); backends raise ``DeviceIOError`` on bus-off.
    """

    kind = "accel"

    def __init__(self, name: str, url, cfg: Mapping | None, clock: Clock, twin: Any = None):
        super().__init__(name, url, cfg, clock, twin)
        self.nodes = nodes_from_cfg(cfg, self.name)
        self.sample_rate_hz = float(cfg_get(cfg, "sample_rate_hz", 500.0))
        self.timeout_s = float(cfg_get(cfg, "timeout_s", 0.5))
        self.time_frame_every = int(cfg_get(cfg, "time_frame_every", 100))
        try:
            self.geometry = AccelGeometry([n.position_m for n in self.nodes], cfg_get(cfg, "fit", "rotation_translation"),
                                          cfg_get(cfg, "pitch_axis", "z"), cfg_get(cfg, "yaw_axis", "y"),
                                          float(cfg_get(cfg, "gravity_m_s2", 9.81)))
        except ValueError as err:
            raise DeviceInitError(self.name, str(err)) from err
        self._names = channel_names(self.nodes)
        self._new_assembler()
        self._offset_ns: int | None = None

    def _new_assembler(self) -> None:
        self.assembler = AccelAssembler(self.nodes, self.sample_rate_hz)
        self._seen = dict(self.assembler.counts)

    def channels(self) -> tuple[str, ...]:
        return self._names

    # -- backend hook ----------------------------------------------------------------------------
    def _read_frames(self) -> FrameBlock:
        """Frames received since the last call (non-blocking). Backends count error frames
        (``error_frames``) and raise ``DeviceIOError`` on bus-off or a dead interface."""
        raise NotImplementedError

    def _read_rows(self):
        """Optional fast path for the in-process simulator: rows already aligned across nodes,
        ``(index, t_us, counts (n, k, 3), status (n, k))``, or None to use :meth:`_read_frames`."""
        return None

    # -- logic -------------------------------------------------------------------------------------
    def _open_internal(self) -> None:
        self._connect()
        now = self.clock.now_ns()
        for st in self.assembler.state:
            st.last_heard_ns = now

    def _connect(self) -> None:
        """Open the bus (CAN backend)."""

    def _sync_counts(self) -> None:
        c = self.assembler.counts
        for k, v in c.items():
            d = v - self._seen.get(k, 0)
            if d:
                self._count(k, d)
        self._seen = dict(c)

    def _poll(self) -> list:
        now = self.clock.now_ns()
        asm = self.assembler
        rows = self._read_rows()
        if rows is None:
            asm.feed(self._read_frames(), now)
            idx, t_us, acc = asm.emit()
        else:
            idx, t_us, acc = asm.feed_rows(*rows, host_now_ns=now)
        self._sync_counts()
        silent = [self.nodes[j].node_id for j, st in enumerate(asm.state)
                  if st.last_heard_ns is not None and now - st.last_heard_ns > self.timeout_s * 1e9 and not st.silent]
        out = []
        if idx.size:
            if self._offset_ns is None:
                self._offset_ns = now - int(round(t_us[-1] * 1000))
            t_ns = np.rint(t_us * 1000).astype(np.int64) + self._offset_ns
            ang = self.geometry.angular(acc)
            values = np.concatenate([ang, acc.reshape(acc.shape[0], -1)], axis=1)
            self._last_rx_ns = int(t_ns[-1])
            out.append(SampleBatch("accel", t_ns, values, idx.astype(np.int64), self._names))
            if self._state in ("timeout", "starting"):
                self._state = "ok"
        if silent:
            for j, st in enumerate(asm.state):
                if self.nodes[j].node_id in silent:
                    st.silent = True
            self._count("timeouts")
            self._state = "timeout"
            raise DeviceTimeout(self.name, f"no frames from node(s) {silent} for {self.timeout_s} s on {self.url.text}")
        return out
