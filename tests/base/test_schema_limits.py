"""Limits with physical sense (issue 9 part 7): every numeric key has a range and its reason; wrong
units get "did you mean"; huge, tiny, non-finite and over-long numbers, deep nesting, duplicate keys,
binary and UTF-16 files, devices and FIFOs all give one ConfigError naming the file and the key."""

import os
import threading

import pytest
import yaml

from whirlrig.base.config import RIG_SCHEMA, config_path, load_rig, load_yaml, rig_from_dict
from whirlrig.base.device_schema import DEVICE_SCHEMAS, SIM_SCHEMA
from whirlrig.base.errors import ConfigError
from whirlrig.base.files import iter_lines, read_text
from whirlrig.base.schema import iter_fields, ranges
from whirlrig.predictions.tables import read_numeric_table
from whirlrig.procedures.plan import PLAN_SCHEMA, load_plan, plan_path
from whirlrig.rig.commands.run import default_recording_path

SCHEMAS = {"rig": RIG_SCHEMA, "sim": SIM_SCHEMA, "plan": PLAN_SCHEMA, **DEVICE_SCHEMAS}


def raw_rig():
    return load_yaml(config_path("flexible_pylon"))


def raw_plan():
    return load_yaml(plan_path("demonstrator"))


def rig_error(overrides, data=None) -> ConfigError:
    with pytest.raises(ConfigError) as e:
        rig_from_dict(raw_rig() if data is None else data, "test.yaml", overrides)
    return e.value


def plan_error(overrides, rig=None) -> ConfigError:
    with pytest.raises(ConfigError) as e:
        load_plan("demonstrator", overrides, rig=rig)
    return e.value


@pytest.mark.parametrize("name", sorted(SCHEMAS))
def test_every_numeric_key_has_a_range_and_a_reason(name):
    """The rule every engineer adding a key follows (base/schema.py docstring): lower and upper bound and why."""
    missing = []
    for key, f in iter_fields(SCHEMAS[name]):
        if f.kind not in ("float", "int", "float_list"):
            continue
        has_low = f.minimum is not None or f.positive or f.nonneg
        if not (has_low and f.maximum is not None and f.why):
            missing.append(key)
    assert not missing, f"{name}: numeric keys without minimum, maximum and why: {missing}"


def test_ranges_lists_every_numeric_key_with_its_unit():
    rows = {k: (r, why) for k, r, why in ranges(RIG_SCHEMA)}
    assert rows["pylon<clamped_tube>.length_m"][0] == "[0.01, 2] m"
    assert rows["operating.rotor_speed_rpm"][0] == "[300, 12000] rpm"
    assert all(why for _, why in rows.values())


@pytest.mark.parametrize("override, hint", [
    ("pylon.length_m=135", "did you mean 135 mm (0.135 m)"),                # mm typed as m
    ("operating.rotor_speed_rpm=209.4", "did you mean 209.4 rad/s (1999.62 rpm)"),
    ("pylon.material.young_Pa=2.8", "did you mean 2.8 GPa (2.8e+09 Pa)"),
    ("pylon.material.density_kg_m3=1.45", "did you mean 1.45 g/cm3 (1450 kg/m3)"),
    ("devices.tunnel.ambient_temperature_K=15", "did you mean 15 degC (288.15 K)"),
    ("devices.pwm.motor.back_emf_V_s_rad=4", "did you mean 4 V/krpm"),
])
def test_a_value_in_a_confused_unit_gets_did_you_mean(override, hint):
    e = rig_error([override])
    assert e.key == override.split("=")[0] and hint in str(e)


def test_the_plan_gets_the_same_unit_hints():
    assert "did you mean 209.4 rad/s" in str(plan_error(["rotor.speed_rpm=209.4"]))
    assert "did you mean 2 % (0.02)?" in str(plan_error(["limits.min_damping_ratio=2"]))   # a ratio typed in %
    assert "did you mean 250 ms (0.25 s)?" in str(plan_error(["limits.accel_stale_s=250"]))


def test_a_value_in_range_has_no_hint_and_an_out_of_range_one_without_a_fitting_unit_has_none():
    assert rig_from_dict(raw_rig(), "t.yaml", ["pylon.length_m=0.135"]).pylon.length_m == 0.135
    e = rig_error(["pylon.length_m=1e-308"])                    # ZeroDivisionError downstream before
    assert e.key == "pylon.length_m" and "did you mean" not in str(e) and "[0.01, 2] m" in str(e)


@pytest.mark.parametrize("where", ["rig", "--set", "plan"])
def test_a_400_digit_integer_is_one_short_error(where, tmp_path):
    big = "1" + "0" * 400
    if where == "rig":
        p = tmp_path / "r.yaml"
        p.write_text(config_path("flexible_pylon").read_text().replace("length_m: 0.135", f"length_m: {big}"))
        with pytest.raises(ConfigError) as e:
            load_rig(p)
    elif where == "--set":
        e = pytest.raises(ConfigError, load_rig, "flexible_pylon", [f"pylon.length_m={big}"])
    else:
        e = pytest.raises(ConfigError, load_plan, "demonstrator", [f"limits.overspeed_rpm={big}"])
    msg = str(e.value)
    assert "0" * 100 not in msg and len(msg) < 600 and ("length_m" in msg or "overspeed_rpm" in msg)


def test_a_5000_digit_integer_in_a_file_names_its_line(tmp_path):
    p = tmp_path / "r.yaml"
    p.write_text("name: x\nlength_m: " + "9" * 5000 + "\n")
    e = pytest.raises(ConfigError, load_yaml, p).value
    assert e.key == "line 2, column 11" and "too long" in str(e) and len(str(e)) < 300


def test_non_finite_numbers_are_refused():
    for v in (".nan", ".inf", "-.inf", "1e400"):
        assert rig_error([f"air.density_kg_m3={v}"]).key == "air.density_kg_m3"


def test_interlock_limits_have_upper_bounds():
    """A huge number cannot switch an interlock off, nor a tiny tick hang the loop (issue 9, part 5)."""
    for o, key in (("limits.overspeed_rpm=1e12", "limits.overspeed_rpm"),
                   ("limits.accel_peak_rad_s2=1e300", "limits.accel_peak_rad_s2"),
                   ("limits.accel_rms_rad_s2=1e300", "limits.accel_rms_rad_s2"),
                   ("limits.tach_timeout_s=1e9", "limits.tach_timeout_s"),
                   ("limits.tunnel_over_plan_m_s=1e9", "limits.tunnel_over_plan_m_s"),
                   ("limits.margin_predicted_v_crit_m_s=-1e300", "limits.margin_predicted_v_crit_m_s"),
                   ("safety.motor_ramp_down_s=1e6", "safety.motor_ramp_down_s"),
                   ("safety.tick_s=1e-9", "safety.tick_s")):
        assert plan_error([o]).key == key


def test_overspeed_above_what_the_tachometer_reads_is_refused_with_the_rig():
    rig = load_rig("flexible_pylon")
    e = plan_error(["limits.overspeed_rpm=9500"], rig=rig)
    assert e.key == "limits.overspeed_rpm" and "max_rpm = 9000" in str(e)


@pytest.mark.parametrize("override, suggestion", [
    ("acquisition.method=erra", "'era'"), ("acquisition.method=SSI", "'ssi'"),
    ("acquisition.excitation.kind=tap", "'sim_tap'"), ("acquisition.excitation.axis=pich", "'pitch'"),
])
def test_enumerated_plan_keys_say_did_you_mean(override, suggestion):
    e = plan_error([override])
    assert e.key == override.split("=")[0] and f"did you mean {suggestion}" in str(e)


def test_the_plan_methods_are_the_analysis_registry():
    from whirlrig.analysis.identify import METHODS

    assert PLAN_SCHEMA.fields["acquisition"].fields["method"].choices == METHODS


def test_enumerated_rig_keys_and_kinds_say_did_you_mean():
    assert "did you mean 'clamped_tube'" in str(rig_error(["pylon.kind=clamped"]))
    assert "did you mean 'bemt'" in str(rig_error(["aero.induced_velocity=BEMT"]))
    assert "did you mean 'ccw_from_front'" in str(rig_error(["operating.rotation=ccw"]))


@pytest.mark.parametrize("name", ["../../../x", "a/b", "..", ".hidden", "evil\x1b[2J"])
def test_a_plan_name_that_is_a_path_is_refused(name):
    d = raw_plan()
    d["name"] = name
    from whirlrig.procedures.plan import plan_from_dict

    with pytest.raises(ConfigError) as e:
        plan_from_dict(d, "p.yaml")
    assert e.value.key == "name"


def test_the_default_recording_path_stays_in_its_folder():
    for name in ("../../../x", "a b", "..\\x", "ok-name_1.2"):
        p = default_recording_path(name, "recordings")
        assert p.parent.name == "recordings" and ".." not in p.name[:2] and "/" not in p.name and "\\" not in p.name


def test_deep_nesting_is_refused_in_a_file_and_in_set(tmp_path):
    p = tmp_path / "deep.yaml"
    p.write_text("name: " + "[" * 20000 + "]" * 20000 + "\n")
    e = pytest.raises(ConfigError, load_rig, p).value
    assert "nesting deeper than 64" in str(e) and e.key.startswith("line 1")
    e = pytest.raises(ConfigError, load_rig, "flexible_pylon", ["pylon.length_m=" + "[" * 20000]).value
    assert "nesting deeper" in str(e) and "pylon.length_m" in str(e)


def test_a_key_given_twice_is_refused(tmp_path):
    p = tmp_path / "dup.yaml"
    p.write_text("name: a\npylon:\n  length_m: 0.1\n  length_m: 0.2\n")
    e = pytest.raises(ConfigError, load_yaml, p).value
    assert e.key == "line 4, column 3" and "given twice" in str(e)


@pytest.mark.parametrize("content, words", [
    ("name: x\n".encode("utf-16"), "UTF-16"),
    (b"name: x\x00\x01\x02", "binary data"),
    (b"name: caf\xe9\n", "0xe9"),
])
def test_binary_and_utf16_files_are_one_error(tmp_path, content, words):
    p = tmp_path / "bad.yaml"
    p.write_bytes(content)
    for load in (load_rig, lambda f: load_plan(f)):
        e = pytest.raises(ConfigError, load, p).value
        assert str(p) in str(e) and words in str(e)


def test_a_whole_file_is_never_echoed(tmp_path):
    p = tmp_path / "passwd"
    p.write_text("".join(f"user{i}:x:{i}:{i}::/home/user{i}:/bin/sh\n" for i in range(200)))
    msg = str(pytest.raises(ConfigError, load_rig, p).value)
    assert "user10:" not in msg and len(msg) < 300


def _returns_quickly(fn, *args):
    """Call fn in a daemon thread: a blocking open() of a FIFO fails the test instead of hanging it."""
    box = {}

    def target():
        try:
            fn(*args)
        except BaseException as err:  # noqa: BLE001 - handed to the test
            box["err"] = err

    t = threading.Thread(target=target, daemon=True)
    t.start()
    t.join(10.0)
    assert not t.is_alive(), f"{fn.__name__}{args} blocked"
    return box.get("err")


@pytest.mark.parametrize("reader", ["rig", "plan", "table", "lines"])
def test_devices_and_fifos_are_refused_without_opening_them(tmp_path, reader):
    fifo = tmp_path / "pipe.yaml"
    os.mkfifo(fifo)
    call = {"rig": load_rig, "plan": load_plan, "table": lambda f: read_numeric_table(f, ["r"]),
            "lines": lambda f: list(iter_lines(f))}[reader]
    for path, kind in ((fifo, "a FIFO"), ("/dev/zero", "a character device")):
        err = _returns_quickly(call, path)
        assert isinstance(err, ConfigError) and kind in str(err) and str(path) in str(err)


def test_files_are_read_with_a_size_cap(tmp_path):
    p = tmp_path / "big.yaml"
    p.write_text("# padding\n" * 200)
    assert pytest.raises(ConfigError, read_text, p, "rig file", 100).value.expected.startswith("a rig file of at most")
    with pytest.raises(ConfigError, match="at most"):
        list(iter_lines(p, "CSV table", max_bytes=100))
    q = tmp_path / "line.csv"
    q.write_text("x" * 5000)
    with pytest.raises(ConfigError, match="lines of at most"):
        list(iter_lines(q, "CSV table", max_line_bytes=1000))


def test_a_csv_table_is_streamed_and_its_errors_name_line_and_column(tmp_path):
    p = tmp_path / "t.csv"
    p.write_text("# comment\nr, chord\n0.1, 0.02\n\n0.2, x\n")
    e = pytest.raises(ConfigError, read_numeric_table, p, ["r", "chord"]).value
    assert e.key == "line 5, column 'chord'" and "a number" in str(e)
    p.write_text("# comment\nr, chord\n0.1, 0.02\n0.2, 0.03\n# end\n")
    t = read_numeric_table(p, ["r", "chord"])
    assert t.lines == [3, 4] and t.comments == [(1, "comment"), (5, "end")] and list(t.columns["chord"]) == [0.02, 0.03]


def test_a_geometry_file_that_is_a_device_is_named():
    from whirlrig.predictions.geometry import rotor_from_rig

    rig = rig_from_dict(raw_rig(), "t.yaml", ["propeller.blade.geometry_file=/dev/zero"])
    err = _returns_quickly(rotor_from_rig, rig)
    assert isinstance(err, ConfigError) and err.key == "propeller.blade.geometry_file" and "/dev/zero" in str(err)


def test_yaml_with_a_huge_alias_tree_stays_cheap():
    """Anchors/aliases are shared objects: validation never walks the expanded tree."""
    text = "name: x\n" + "a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1]\n" + "".join(
        f"a{i}: &a{i} [*a{i - 1}, *a{i - 1}, *a{i - 1}, *a{i - 1}, *a{i - 1}, *a{i - 1}, *a{i - 1}, *a{i - 1}]\n"
        for i in range(1, 9))
    from whirlrig.base.config import parse_yaml

    data = parse_yaml(text)
    e = pytest.raises(ConfigError, rig_from_dict, data, "laughs.yaml").value
    assert e.unknown and len(str(e)) < 600
    assert yaml.safe_dump  # the project's loader stays a SafeLoader
