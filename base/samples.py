"""One sample type (ARCHITECTURE.md: "One sample type").

Only drivers create samples. The recorder, the live view, the procedure and
the analysis only consume them. ``t_ns`` is the *device* time (the device's
own counter converted to ns on the host clock's time base), never the host
receive time.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Sample", "SampleBatch"]


@dataclass(frozen=True, slots=True)
class Sample:
    """One reading of one channel.

    Attributes
    ----------
    channel : str
        Channel name, e.g. ``"tach.rpm"``, ``"tunnel.speed_m_s"``.
    t_ns : int
        Device timestamp in nanoseconds.
    values : tuple[float, ...]
        The reading, in SI units (the channel's schema names each value).
    seq : int
        Sequence number of the device (sample counter), for loss detection.
    """

    channel: str
    t_ns: int
    values: tuple
    seq: int = 0


@dataclass(frozen=True)
class SampleBatch:
    """A block of equally-typed samples of one channel (e.g. accelerometer frames).

    ``t_ns`` has shape (n,), ``values`` shape (n, k), ``seq`` shape (n,).
    ``names`` gives the k value names with units (``"pitch_acc_rad_s2"``).
    """

    channel: str
    t_ns: np.ndarray
    values: np.ndarray
    seq: np.ndarray
    names: tuple = field(default=())

    def __len__(self) -> int:
        return int(self.t_ns.shape[0])
