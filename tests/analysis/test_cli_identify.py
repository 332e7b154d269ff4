"""``whirl identify FILE``: CSV and MCAP input, JSON output, clear errors for bad files."""

import json
import sys

import numpy as np
import pytest

from whirlrig.analysis.signals import SyntheticMode, free_decay
from whirlrig.rig.cli import main
from whirlrig.rig.commands.identify import SignalFileError, load_signals

MODES = (SyntheticMode(1.9, 0.01, "backward"), SyntheticMode(3.6, 0.015, "forward", 0.6, 0.5, 70.0))


@pytest.fixture(scope="module")
def record():
    return free_decay(MODES, seed=3)


def _write_csv(path, rec, header="time_s,pitch,yaw", comment=True, n=None):
    n = rec.t_s.size if n is None else n
    with open(path, "w") as f:
        if comment:
            f.write("# synthetic free decay, 500 Hz\n")
        f.write(header + "\n")
        for i in range(n):
            f.write(f"{rec.t_s[i]:.6f},{rec.signals['pitch'][i]:.8e},{rec.signals['yaw'][i]:.8e}\n")
    return str(path)


def test_identify_csv_json(tmp_path, record, capsys):
    path = _write_csv(tmp_path / "tap.csv", record)
    assert main(["identify", path, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    modes = out["modes"]
    assert [m["whirl"] for m in modes] == ["backward", "forward"]
    for m, true in zip(modes, MODES):
        assert m["frequency_hz"] == pytest.approx(true.frequency_hz, rel=2e-3)
        assert m["damping_ratio"] == pytest.approx(true.damping_ratio, rel=0.05)
        assert m["method"] == "era"
        assert 0 < m["frequency_std_hz"] < 0.01 and 0 < m["damping_ratio_std"] < 0.001
        assert set(m) >= {"frequency_hz", "damping_ratio", "whirl", "method", "frequency_std_hz", "damping_ratio_std"}


def test_identify_csv_table_options(tmp_path, record, capsys):
    path = _write_csv(tmp_path / "tap.csv", record)
    assert main(["identify", path, "--method", "logdec", "--band", "1", "6", "--window", "0", "20"]) == 0
    text = capsys.readouterr().out
    assert "logdec" in text and "backward" in text and "forward" in text
    # a single channel: no whirl tag
    assert main(["identify", path, "--channels", "pitch", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {m["whirl"] for m in out["modes"]} == {"unknown"}
    # the clockwise propeller swaps the tags
    assert main(["identify", path, "--rotation", "cw_from_front", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [m["whirl"] for m in out["modes"]] == ["forward", "backward"]


@pytest.mark.parametrize("mutate, expected", [
    (lambda L: L.__setitem__(50, "0.096000,abc,0.1"), r"line 51, column 'pitch': expected a number, got 'abc'"),
    (lambda L: L.__setitem__(50, "0.096000,0.1"), r"line 51: expected 3 comma-separated values"),
    (lambda L: L.__setitem__(1, "t,pitch,yaw"), r"'time_s' column"),
    (lambda L: L.__setitem__(1, "time_s,pitch,pitch"), r"duplicate column names"),
    (lambda L: L.__setitem__(60, "0.5,0.1,0.2"), r"line 61, column 'time_s': time_s must (increase|be uniformly)"),
    (lambda L: L.__setitem__(70, "0.136000,nan,0.2"), r"line 71, column 'pitch': expected a finite number"),
    (lambda L: L.__delitem__(slice(5, None)), r"only 3 data rows"),
])
def test_bad_csv_names_file_line_and_column(tmp_path, record, capsys, mutate, expected):
    path = _write_csv(tmp_path / "bad.csv", record, n=400)
    lines = open(path).read().splitlines()
    mutate(lines)
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")
    assert main(["identify", path]) == 2
    err = capsys.readouterr().err
    assert "bad.csv" in err
    assert __import__("re").search(expected, err), err
    assert "Traceback" not in err


def test_file_level_errors(tmp_path, record, capsys):
    assert main(["identify", str(tmp_path / "missing.csv")]) == 2
    assert "missing.csv: no such file" in capsys.readouterr().err
    p = tmp_path / "x.txt"
    p.write_text("time_s,pitch\n")
    assert main(["identify", str(p)]) == 2
    assert "unsupported file type '.txt'" in capsys.readouterr().err
    empty = tmp_path / "empty.csv"
    empty.write_text("# only a comment\n")
    assert main(["identify", str(empty)]) == 2
    assert "empty file" in capsys.readouterr().err
    path = _write_csv(tmp_path / "ok.csv", record, n=2000)
    assert main(["identify", path, "--step", "2"]) == 2
    assert "--step selects a procedure step of an MCAP" in capsys.readouterr().err
    assert main(["identify", path, "--channels", "pitch,roll"]) == 2
    assert "['roll'] not in the header" in capsys.readouterr().err
    assert main(["identify", path, "--window", "5", "1"]) == 2
    assert "T1 > T0" in capsys.readouterr().err


def test_mcap_recording_roundtrip(tmp_path, record, capsys):
    from whirlrig.rig.recording import Recorder
    from whirlrig.base.samples import SampleBatch

    path = tmp_path / "run.mcap"
    t_ns = np.round(record.t_s * 1e9).astype(np.int64)
    vals = np.column_stack([record.signals["pitch"], record.signals["yaw"]])
    with Recorder(path) as rec:
        for i in range(0, t_ns.size, 500):  # one message per 1 s driver batch
            rec.write_item(SampleBatch("accel", t_ns[i:i + 500], vals[i:i + 500], np.arange(i, min(i + 500, t_ns.size)),
                                       ("pitch_acc_rad_s2", "yaw_acc_rad_s2")))
    t, sig = load_signals(path, ["pitch", "yaw"])
    assert set(sig) == {"pitch", "yaw"} and t.size == record.t_s.size
    assert main(["identify", str(path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [m["whirl"] for m in out["modes"]] == ["backward", "forward"]


def test_mcap_without_recording_module_is_a_clear_error(tmp_path, monkeypatch, capsys):
    import whirlrig.rig as rig_pkg

    path = tmp_path / "run.mcap"
    path.write_bytes(b"\x89MCAP0\r\n")
    monkeypatch.delattr(rig_pkg, "recording", raising=False)
    monkeypatch.setitem(sys.modules, "whirlrig.rig.recording", None)
    with pytest.raises(Exception) as exc:
        load_signals(path, ["pitch"])
    assert "MCAP support needs the recording module" in str(exc.value)
    assert main(["identify", str(path)]) == 2
    assert "MCAP support needs the recording module" in capsys.readouterr().err


def test_signal_file_error_is_a_rig_error():
    from whirlrig.base.errors import RigError

    e = SignalFileError("a.csv", "expected a number", line=3, column="yaw")
    assert isinstance(e, RigError) and str(e) == "a.csv, line 3, column 'yaw': expected a number"


def test_json_has_the_damping_std_and_ssi_on_a_free_decay_warns(tmp_path, record, capsys):
    path = _write_csv(tmp_path / "tap.csv", record)
    assert main(["identify", path, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["warnings"] == []
    for m in out["modes"]:
        assert m["damping_std"] == m["damping_ratio_std"] and m["damping_std"] > 0
    assert main(["identify", path, "--method", "ssi", "--json"]) == 0
    got = capsys.readouterr()
    assert "warning" in got.err and "biased" in got.err and "tap.csv" in got.err
    assert json.loads(got.out)["warnings"] and "biased" in json.loads(got.out)["warnings"][0]


def test_bad_records_are_one_clear_line_and_exit_2(tmp_path, record, capsys):
    t = record.t_s[:6000]
    flat = tmp_path / "flat.csv"
    flat.write_text("time_s,pitch,yaw\n" + "".join(f"{x:.6f},0.25,{np.sin(x):.6f}\n" for x in t))
    assert main(["identify", str(flat)]) == 2
    err = capsys.readouterr().err
    assert "flat.csv" in err and "'pitch' is constant" in err and len(err.strip().splitlines()) == 1
    short = tmp_path / "short.csv"
    short.write_text("time_s,pitch,yaw\n" + "".join(f"{x:.6f},{np.sin(9 * x):.6f},{np.cos(9 * x):.6f}\n"
                                                   for x in t[:1000]))
    assert main(["identify", str(short)]) == 2
    err = capsys.readouterr().err
    assert "too short to decide" in err and "Traceback" not in err


def test_rpm_column_is_the_measured_rotor_speed(tmp_path, capsys):
    from whirlrig.analysis.simulate import Forcing, LinearPylon, Lines, Tap, simulate

    rec = simulate(LinearPylon.whirl((2.0, 0.01), (3.8, 0.02)), fs_hz=200, duration_s=40, forcing=Forcing(0, "none"),
                   taps=[Tap(1.0, (0.01, 0.0))], snr_db=30, lines=Lines(rpm=180.0, orders=((1, 1.0), (2, 0.5))), seed=2)
    path = tmp_path / "ground.csv"
    with open(path, "w") as f:
        f.write("time_s,pitch,yaw,rpm\n")
        for i in range(rec.t_s.size):
            f.write(f"{rec.t_s[i]:.6f},{rec.signals['pitch_rad'][i]:.8e},{rec.signals['yaw_rad'][i]:.8e},"
                    f"{rec.rpm[i]:.3f}\n")
    assert main(["identify", str(path), "--json"]) == 0
    freqs = [m["frequency_hz"] for m in json.loads(capsys.readouterr().out)["modes"]]
    assert any(abs(f - 2.0) < 0.02 for f in freqs) and not any(abs(f - 3.0) < 0.03 for f in freqs)
