"""Errors before the work (issue 13): every command, given a missing file, a directory passed as a
file or an unwritable output path, prints one line and exits 2 before doing any work; every OSError
and ValueError reaching the CLI is one line with a documented exit code."""

import errno

import pytest

from whirlrig.rig.cli import main
from whirlrig.rig.commands import _paths

SWEEP = ["--param", "pylon.length_m=0.10:0.12:0.01"]
MAP = ["--x", "pylon.length_m=0.10:0.12:2", "--y", "pylon.material.young_Pa=2e9:3e9:2"]


@pytest.fixture
def paths(tmp_path):
    junk = tmp_path / "junk.mcap"               # a regular file: passes the input check, fails later
    junk.write_bytes(b"not an mcap file")
    blocker = tmp_path / "blocker"               # a regular file in the way: nothing can be made under it
    blocker.write_text("x")
    (tmp_path / "adir.yaml").mkdir()
    (tmp_path / "adir.csv").mkdir()
    (tmp_path / "adir.mcap").mkdir()
    return {"missing": str(tmp_path / "missing"), "dir_yaml": str(tmp_path / "adir.yaml"),
            "dir_csv": str(tmp_path / "adir.csv"), "dir_mcap": str(tmp_path / "adir.mcap"),
            "junk": str(junk), "unwritable": str(blocker / "sub" / "out"), "ok_out": str(tmp_path / "ok.yaml")}


# (name, argv with {placeholders}, the path the one line must name)
CASES = [
    ("rig-missing", ["rig", "show", "{missing}"], "{missing}"),
    ("rig-dir", ["rig", "show", "{dir_yaml}"], "{dir_yaml}"),
    ("propeller-missing", ["propeller", "{missing}"], "{missing}"),
    ("propeller-dir", ["propeller", "{dir_yaml}"], "{dir_yaml}"),
    ("propeller-unwritable", ["propeller", "flexible_pylon", "--plot", "{unwritable}"], "--plot {unwritable}"),
    ("predict-missing", ["predict", "{missing}"], "{missing}"),
    ("predict-dir", ["predict", "{dir_yaml}"], "{dir_yaml}"),
    ("predict-unwritable", ["predict", "flexible_pylon", "--plot", "{unwritable}"], "--plot {unwritable}"),
    ("sweep-missing", ["sweep", "{missing}", *SWEEP], "{missing}"),
    ("sweep-dir", ["sweep", "{dir_yaml}", *SWEEP], "{dir_yaml}"),
    ("sweep-unwritable", ["sweep", "flexible_pylon", *SWEEP, "--plot", "{unwritable}"], "--plot {unwritable}"),
    ("map-missing", ["map", "{missing}", *MAP], "{missing}"),
    ("map-dir", ["map", "{dir_yaml}", *MAP], "{dir_yaml}"),
    ("map-unwritable", ["map", "flexible_pylon", *MAP, "--plot", "{unwritable}"], "--plot {unwritable}"),
    ("devices-missing", ["devices", "{missing}"], "{missing}"),
    ("devices-dir", ["devices", "{dir_yaml}"], "{dir_yaml}"),
    ("run-plan-missing", ["run", "{missing}", "--rig", "flexible_pylon"], "{missing}"),
    ("run-plan-dir", ["run", "{dir_yaml}", "--rig", "flexible_pylon"], "{dir_yaml}"),
    ("run-rig-missing", ["run", "demonstrator", "--rig", "{missing}"], "{missing}"),
    ("run-rig-dir", ["run", "demonstrator", "--rig", "{dir_yaml}"], "{dir_yaml}"),
    ("run-record-unwritable", ["run", "demonstrator", "--rig", "flexible_pylon", "--record", "{unwritable}"],
     "--record {unwritable}"),
    ("run-record-dir", ["run", "demonstrator", "--rig", "flexible_pylon", "--record", "{dir_mcap}"],
     "--record {dir_mcap}"),
    ("run-rrd-unwritable", ["run", "demonstrator", "--rig", "flexible_pylon", "--rrd", "{unwritable}"],
     "--rrd {unwritable}"),
    ("identify-missing", ["identify", "{missing}.csv"], "{missing}.csv"),
    ("identify-dir", ["identify", "{dir_csv}"], "{dir_csv}"),
    ("analyze-missing", ["analyze", "{missing}.mcap"], "{missing}.mcap"),
    ("analyze-dir", ["analyze", "{dir_mcap}"], "{dir_mcap}"),
    ("analyze-unwritable", ["analyze", "{junk}", "--report", "{unwritable}"], "--report {unwritable}"),
    ("calibrate-missing", ["calibrate", "{missing}", "--rig", "flexible_pylon", "-o", "{ok_out}"], "{missing}"),
    ("calibrate-dir", ["calibrate", "{dir_mcap}", "--rig", "flexible_pylon", "-o", "{ok_out}"], "{dir_mcap}"),
    ("calibrate-unwritable", ["calibrate", "{junk}", "--rig", "flexible_pylon", "-o", "{unwritable}"],
     "-o {unwritable}"),
    ("calibrate-report-unwritable", ["calibrate", "{junk}", "--rig", "flexible_pylon", "-o", "{ok_out}",
                                     "--report", "{unwritable}"], "--report {unwritable}"),
    ("calibrate-rig-missing", ["calibrate", "{junk}", "--rig", "{missing}", "-o", "{ok_out}"], "{missing}"),
    ("recover-missing", ["recover", "{missing}.mcap"], "{missing}.mcap"),
    ("recover-dir", ["recover", "{dir_mcap}"], "{dir_mcap}"),
    ("recover-unwritable", ["recover", "{junk}", "-o", "{unwritable}"], "-o {unwritable}"),
]


@pytest.fixture
def no_work(monkeypatch):
    """Every command's work fails the test if it starts: the errors must come before it."""
    def forbidden(*a, **k):
        raise AssertionError("the work started before the paths were checked")

    import whirlrig.drivers.rigset as rigset
    import whirlrig.predictions.model as model
    import whirlrig.rig.commands.analyze as analyze
    import whirlrig.rig.commands.calibrate as calibrate
    import whirlrig.rig.commands.recover as recover

    monkeypatch.setattr(model, "build_model", forbidden)
    monkeypatch.setattr(rigset, "open_rig_devices", forbidden)
    monkeypatch.setattr(analyze, "analyze_recording", forbidden)
    monkeypatch.setattr(calibrate, "calibrate_recording", forbidden)
    monkeypatch.setattr(recover, "recover", forbidden)


@pytest.mark.parametrize("name, argv, named", CASES, ids=[c[0] for c in CASES])
def test_each_command_refuses_bad_paths_in_one_line_before_the_work(name, argv, named, paths, no_work, capsys):
    argv = [a.format(**paths) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"whirl {argv[0]}: error: "), err
    assert named.format(**paths) in lines[0] and "Traceback" not in err


def test_a_proc_path_fails_at_once(no_work, capsys):
    assert main(["analyze", __file__, "--report", "/proc/whirl-rig-test/x"]) == 2
    assert "--report /proc/whirl-rig-test/x: cannot create it" in capsys.readouterr().err
    assert main(["predict", "flexible_pylon", "--plot", "/proc/whirl-rig-test/p"]) == 2
    assert "--plot /proc/whirl-rig-test/p" in capsys.readouterr().err


def test_record_into_a_missing_folder_needs_mkdir(tmp_path, no_work, capsys):
    rec = tmp_path / "new" / "deeper" / "x.mcap"
    assert main(["run", "demonstrator", "--rig", "flexible_pylon", "--record", str(rec)]) == 2
    err = capsys.readouterr().err
    assert "does not exist" in err and "--mkdir" in err
    assert not (tmp_path / "new").exists()
    assert _paths.output_file(rec, "--record", mkdir=True) == rec and rec.parent.is_dir()


def test_output_dir_is_created_and_a_file_is_not_a_dir(tmp_path):
    assert _paths.output_dir(tmp_path / "a" / "b", "--report").is_dir()
    with pytest.raises(Exception, match="not a directory"):
        _paths.output_dir(__file__, "--report")
    with pytest.raises(Exception, match="character device"):
        _paths.output_file("/dev/full", "--record")


def test_a_text_file_given_as_a_rig_is_not_echoed(tmp_path, capsys):
    p = tmp_path / "passwd"
    p.write_text("".join(f"user{i}:x:{i}:{i}:User {i}:/home/user{i}:/bin/sh\n" for i in range(500)))
    assert main(["predict", str(p)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and len(err) < 400 and "user10:" not in err


@pytest.mark.parametrize("command", [["devices", "flexible_pylon"], ["run", "demonstrator", "--rig", "flexible_pylon"]])
def test_hardware_backend_refuses_simulated_devices_and_names_them(command, no_work, capsys):
    assert main([*command, "--backend", "hardware"]) == 2
    err = capsys.readouterr().err
    assert "pwm sim://" in err and "tach sim://" in err and "--backend sim or wire" in err


@pytest.mark.parametrize("error, code, text", [
    (OSError(errno.ENOSPC, "No space left on device", "/data/x.mcap"), 74, "/data/x.mcap: No space left on device"),
    (OSError(errno.EIO, "Input/output error"), 74, "Input/output error"),
    (FileNotFoundError(errno.ENOENT, "No such file or directory", "/x/y"), 2, "/x/y: No such file or directory"),
    (PermissionError(errno.EACCES, "Permission denied", "/root/z"), 2, "/root/z: Permission denied"),
    (ValueError("bad\nvalue " + "x" * 2000), 2, "bad value xxx"),
])
def test_os_and_value_errors_are_one_line_and_a_documented_code(monkeypatch, capsys, error, code, text):
    import whirlrig.rig.commands.rig_show as rig_show

    def fail(args):
        raise error

    monkeypatch.setattr(rig_show, "run", fail)
    assert main(["rig", "show", "flexible_pylon"]) == code
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and text in err and len(err) < 500 and "Traceback" not in err


@pytest.mark.parametrize("key, got", [("safety.tick_s=1e-9", "got 1e-09"),
                                      ("limits.accel_peak_rad_s2=1e300", "got 1e+300")])
def test_a_long_range_error_keeps_what_it_got(capsys, key, got):
    """A range error whose reason is long loses its middle, never its end: the operator sees the value."""
    assert main(["run", "demonstrator", "--rig", "flexible_pylon", "--backend", "sim", "--fast",
                 "--set", f"plan.{key}"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and got in err and key.split("=")[0] in err and len(err) < 500


def test_whirl_traceback_shows_the_traceback(monkeypatch):
    import whirlrig.rig.commands.rig_show as rig_show

    def fail(args):
        raise ValueError("boom")

    monkeypatch.setattr(rig_show, "run", fail)
    monkeypatch.setenv("WHIRL_TRACEBACK", "1")
    with pytest.raises(ValueError, match="boom"):
        main(["rig", "show", "flexible_pylon"])


def test_the_exit_codes_are_documented_in_the_readme():
    from pathlib import Path

    from whirlrig.rig.commands._exit import EXIT_BAD_INPUT, EXIT_IO_ERROR

    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text(encoding="utf-8")
    for code in (0, 1, EXIT_BAD_INPUT, 3, 4, EXIT_IO_ERROR, 130):
        assert f"| {code} |" in readme


def test_the_default_recording_folder_is_checked_but_not_made_before_the_work(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    out = _paths.output_file(tmp_path / "recordings" / "x.mcap", "--record", later=True)
    assert out.name == "x.mcap" and not (tmp_path / "recordings").exists()
    (tmp_path / "blocker").write_text("x")
    with pytest.raises(Exception, match="not a directory"):
        _paths.output_file(tmp_path / "blocker" / "recordings" / "x.mcap", "--record", later=True)


def test_a_refused_run_leaves_nothing_behind(tmp_path, monkeypatch, no_work, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["run", "demonstrator", "--rig", "flexible_pylon", "--rrd", str(tmp_path / "no" / "x.rrd")]) == 2
    assert list(tmp_path.iterdir()) == []
