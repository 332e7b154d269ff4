"""``whirl identify FILE``: frequency, damping and whirl direction of the modes in a CSV or MCAP file.

Thin: :func:`load_signals` reads the file (dispatching on its suffix), then
:func:`whirlrig.analysis.identify.identify` does the work and this module
prints a table or JSON.

CSV format: an optional block of ``#`` comment lines, a header row with a
``time_s`` column and one column per channel, then one row per sample (comma
separated, numbers only, uniform time step). Columns named ``pitch`` and
``yaw`` enable the backward/forward whirl tag.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
from pathlib import Path

import numpy as np

from ...base.errors import RigError
from ...base.files import iter_lines

__all__ = ["configure", "run", "load_signals", "SignalFileError"]


class SignalFileError(RigError, ValueError):
    """A signal file (CSV) cannot be read: names the file, the line/column and what was expected."""

    def __init__(self, file: str, message: str, *, line: int | None = None, column: str | None = None):
        self.file = str(file)
        self.line = line
        self.column = column
        where = self.file
        if line is not None:
            where += f", line {line}"
        if column is not None:
            where += f", column '{column}'"
        super().__init__(f"{where}: {message}")


# ------------------------------------------------------------------------------------------------
# loading


#: a signal CSV: 8 channels at 2 kHz for 10 minutes is about 150 MB
SIGNAL_MAX_BYTES = 512 * 1024 * 1024


def _load_csv(path: str, channels, window) -> tuple[np.ndarray, dict]:
    # streamed line by line from a regular UTF-8 file of bounded size (base/files.py)
    text_lines = (text for _, text in iter_lines(path, "CSV signal file", SIGNAL_MAX_BYTES))
    reader = csv.reader(text_lines)
    header = None
    header_line = 0
    rows = []
    lines = []
    try:
        for row in reader:
            ln = reader.line_num
            if not row or all(not c.strip() for c in row):
                continue
            if header is None:
                if row[0].lstrip().startswith("#"):
                    continue
                header = [c.strip() for c in row]
                header_line = ln
                continue
            rows.append(row)
            lines.append(ln)
    except csv.Error as err:
        raise SignalFileError(path, f"not a readable CSV text file ({err})",
                              line=getattr(reader, "line_num", None)) from err
    if header is None:
        raise SignalFileError(path, "empty file: expected a header row with a 'time_s' column and channel columns")
    for i, name in enumerate(header):
        if not name:
            raise SignalFileError(path, f"header column {i + 1} has no name", line=header_line)
    dup = sorted({n for n in header if header.count(n) > 1})
    if dup:
        raise SignalFileError(path, f"duplicate column names {dup} in the header", line=header_line)
    if "time_s" not in header:
        raise SignalFileError(path, f"the header must have a 'time_s' column (time in seconds); found {header}",
                              line=header_line)
    available = [n for n in header if n != "time_s"]
    if not available:
        raise SignalFileError(path, "no channel column besides 'time_s'", line=header_line)
    wanted = list(channels) if channels else available
    missing = [c for c in wanted if c not in header or c == "time_s"]
    if missing:
        raise SignalFileError(path, f"channel(s) {missing} not in the header; available: {available}",
                              line=header_line)
    if len(rows) < 16:
        raise SignalFileError(path, f"only {len(rows)} data rows: expected at least 16 samples")
    cols = [header.index("time_s")] + [header.index(c) for c in wanted]
    data = np.empty((len(rows), len(cols)))
    ncol = len(header)
    for r, (row, ln) in enumerate(zip(rows, lines)):
        if len(row) != ncol:
            raise SignalFileError(path, f"expected {ncol} comma-separated values ({', '.join(header)}), "
                                        f"got {len(row)}", line=ln)
        for k, c in enumerate(cols):
            txt = row[c].strip()
            try:
                v = float(txt)
            except ValueError:
                raise SignalFileError(path, f"expected a number, got {txt!r}", line=ln, column=header[c]) from None
            if not math.isfinite(v):
                raise SignalFileError(path, f"expected a finite number, got {txt!r}", line=ln, column=header[c])
            data[r, k] = v
    t = data[:, 0]
    dt = np.diff(t)
    med = float(np.median(dt))
    bad = (dt <= 0) | (np.abs(dt - med) > 0.01 * abs(med))
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0]) + 1  # first row whose step is wrong
        if dt[i - 1] <= 0:
            msg = f"time_s must increase strictly: {t[i]:.9g} s after {t[i - 1]:.9g} s"
        else:
            msg = (f"time_s must be uniformly sampled (step {med:.6g} s within 1 %); "
                   f"the step before this row is {dt[i - 1]:.6g} s")
        raise SignalFileError(path, msg, line=lines[i], column="time_s")
    sig = {c: data[:, k + 1] for k, c in enumerate(wanted)}
    if window is not None:
        m = (t >= window[0]) & (t <= window[1])
        if np.count_nonzero(m) < 16:
            raise SignalFileError(path, f"the window {window[0]:g}-{window[1]:g} s holds {np.count_nonzero(m)} "
                                        f"samples (the file spans {t[0]:g}-{t[-1]:g} s)")
        t = t[m]
        sig = {k: v[m] for k, v in sig.items()}
    return t, sig


def _load_mcap(path: str, channels, step, window) -> tuple[np.ndarray, dict]:
    try:
        from .. import recording  # lazily: MCAP support lives in the recording module
    except ModuleNotFoundError as err:
        if err.name and err.name.endswith("recording"):
            raise RigError(f"{path}: MCAP support needs the recording module whirlrig.rig.recording, "
                           "which is not available in this installation") from err
        raise
    read_channels = getattr(recording, "read_channels", None)
    if read_channels is None:
        raise RigError(f"{path}: MCAP support needs whirlrig.rig.recording.read_channels, which does not exist yet")
    if not os.path.exists(path):
        raise SignalFileError(path, "no such file")
    names = list(channels) if channels else ["pitch", "yaw"]
    try:
        t, sig = read_channels(path, names, step=None if step is None else step - 1, window=window)
    except RigError:
        raise
    except (ValueError, KeyError) as err:
        raise SignalFileError(path, str(err)) from err
    t = np.asarray(t, float)
    if t.size < 16:
        raise SignalFileError(path, f"only {t.size} samples in the selection (step {step}, window {window})")
    # device timestamps jitter and frames can be lost: put the samples on a uniform grid
    dt = np.diff(t)
    med = float(np.median(dt))
    if np.any(dt <= 0) or np.any(np.abs(dt - med) > 0.01 * med):
        keep = np.concatenate([[True], dt > 0])
        t, sig = t[keep], {k: np.asarray(v, float)[keep] for k, v in sig.items()}
        tu = t[0] + med * np.arange(int(math.floor((t[-1] - t[0]) / med)) + 1)
        sig = {k: np.interp(tu, t, v) for k, v in sig.items()}
        t = tu
    return t, {k: np.asarray(v, float) for k, v in sig.items()}


def load_signals(path, channels=None, step: int | None = None, window: tuple | None = None):
    """Read time and channels from a CSV or MCAP file.

    Parameters
    ----------
    path : str or path
        ``.csv`` (header row, ``time_s`` and channel columns) or ``.mcap`` (a
        recording of ``whirl run``; read with
        :func:`whirlrig.rig.recording.read_channels`).
    channels : sequence of str, optional
        Channels to read (CSV default: every column but ``time_s``; MCAP
        default: ``pitch`` and ``yaw``).
    step : int, optional
        MCAP only: the acquisition window of this procedure step.
    window : (float, float), optional
        Time window [s].

    Returns
    -------
    t_s : ndarray
        Uniform sample times [s].
    signals : dict[str, ndarray]

    Raises
    ------
    SignalFileError
        The file is missing or malformed (message names file, line, column).
    RigError
        MCAP support is missing.
    """
    path = str(path)
    suffix = Path(path).suffix.lower()
    if window is not None:
        w0, w1 = (float(x) for x in window)
        if not w1 > w0:
            raise SignalFileError(path, f"--window T0 T1 needs T1 > T0, got {w0:g} {w1:g}")
        window = (w0, w1)
    if suffix == ".csv":
        if step is not None:
            raise SignalFileError(path, "--step selects a procedure step of an MCAP recording; a CSV has none "
                                        "(use --window T0 T1)")
        return _load_csv(path, channels, window)
    if suffix == ".mcap":
        return _load_mcap(path, channels, step, window)
    raise SignalFileError(path, f"unsupported file type '{suffix or '(none)'}': expected a .csv or an .mcap file")


# ------------------------------------------------------------------------------------------------
# command


def configure(parser: argparse.ArgumentParser) -> None:
    from whirlrig.analysis.identify import DEFAULT_BAND_HZ, METHODS

    parser.add_argument("file", metavar="FILE",
                        help="CSV file (header row with a time_s column and one column per channel; columns "
                             "named pitch and yaw enable the whirl-direction tag) or an MCAP recording")
    parser.add_argument("--method", choices=METHODS, default="auto",
                        help="auto (default): ERA on a tap/release free decay, SSI on ambient (turbulence) "
                             "response; era: ERA (NExT-ERA on ambient data); logdec: logarithmic decrement of a "
                             "free decay; ssi: covariance-driven stochastic subspace identification; rdt: random "
                             "decrement signatures of ambient data")
    parser.add_argument("--channels", metavar="A,B", default=None,
                        help="comma-separated channels to use (CSV default: all columns; MCAP default: pitch,yaw)")
    parser.add_argument("--band", nargs=2, type=float, metavar=("LO", "HI"), default=list(DEFAULT_BAND_HZ),
                        help=f"frequency band of the modes in Hz (default {DEFAULT_BAND_HZ[0]:g} "
                             f"{DEFAULT_BAND_HZ[1]:g})")
    parser.add_argument("--rotation", choices=("ccw_from_front", "cw_from_front"), default="ccw_from_front",
                        help="propeller spin seen from the front (upstream); sets which whirl is backward "
                             "(default ccw_from_front, the thesis's propeller)")
    parser.add_argument("--excitation", choices=("auto", "free_decay", "ambient"), default="auto",
                        help="auto (default): free decay if a tap or release is found, else ambient")
    parser.add_argument("--step", type=int, metavar="N", default=None,
                        help="MCAP: identify on the acquisition window of procedure step N (numbered from 1, "
                             "as on the console and in the report)")
    parser.add_argument("--window", nargs=2, type=float, metavar=("T0", "T1"), default=None,
                        help="identify on this time window only, in seconds")
    parser.add_argument("--rpm", type=float, metavar="RPM", default=None,
                        help="measured rotor speed [rpm]: its orders (1P, 3P, harmonics) are removed and never "
                             "reported as modes (a CSV column named rpm is used as the measured rotor speed, sample "
                             "by sample)")
    parser.add_argument("--json", action="store_true",
                        help='print {"modes": [{"frequency_hz", "damping_ratio", "damping_std", "whirl", "method", '
                             '"frequency_std_hz", "damping_ratio_std", ...}], "warnings": [...], "oscillations": [...]} with '
                             'only the modes it stands behind (damping signed: negative for a growing mode) and the '
                             'stationary whirling lines apart (a limit cycle or an external line)')


def run(args) -> int:
    from whirlrig.analysis.identify import identify

    from ._paths import input_file

    input_file(args.file, "CSV or MCAP signal file")
    channels = None
    if args.channels:
        channels = [c.strip() for c in args.channels.split(",") if c.strip()]
        if not channels:
            raise SignalFileError(args.file, f"--channels {args.channels!r} names no channel")
    t, sig = load_signals(args.file, channels, step=args.step, window=args.window)
    rpm = getattr(args, "rpm", None)
    for name in ("rpm", "rotor_rpm", "rpm_rpm"):
        if name in sig and len(sig) > 1:          # the measured rotor speed, not a channel to identify
            rpm = sig.pop(name)
            break
    try:
        res = identify(t, sig, method=args.method, band_hz=tuple(args.band), rotation=args.rotation,
                       excitation=args.excitation, rpm=rpm)
    except ValueError as err:
        raise RigError(f"{args.file}: {err}") from err
    for w in res.warnings:
        print(f"whirl identify: warning: {args.file}: {w}", file=sys.stderr)
    if args.json:
        out = res.to_dict()
        out["file"] = str(args.file)
        print(json.dumps(out, indent=2))
        return 0
    print(_table(args.file, res))
    return 0


def _table(file, res) -> str:
    head = (f"{file}: {res.excitation.replace('_', ' ')} {res.window_s[0]:.2f}-{res.window_s[1]:.2f} s, "
            f"method {res.method}" + (f" (model order {res.order})" if res.order else "")
            + f", channels {', '.join(res.diagnostics.get('channels', []))}")
    if not res.modes:
        return head + "\n  no mode identified in the band " + "-".join(f"{x:g}" for x in res.diagnostics["band_hz"]) + " Hz"
    lines = [head, f"  {'frequency [Hz]':>22}  {'damping ratio [%]':>20}  {'whirl':<9} {'Delta [deg]':>11} "
                   f"{'R':>5} {'std/CRB':>8}"]
    for m in res.modes:
        fstd = f"{m.frequency_std_hz:.4f}" if math.isfinite(m.frequency_std_hz) else "?"
        zstd = f"{100 * m.damping_ratio_std:.3f}" if math.isfinite(m.damping_ratio_std) else "?"
        ph = f"{m.phase_deg:.1f}" if m.phase_deg is not None and math.isfinite(m.phase_deg) else "-"
        rr = f"{m.amplitude_ratio:.2f}" if m.amplitude_ratio is not None else "-"
        crb = f"{m.crb_ratio:.2f}" if m.crb_ratio is not None else "-"
        lines.append(f"  {m.frequency_hz:>11.4f} +- {fstd:<7}  {100 * m.damping_ratio:>9.3f} +- {zstd:<7}  "
                     f"{m.whirl:<9} {ph:>11} {rr:>5} {crb:>8}")
    return "\n".join(lines)
