"""Rig description: loading, overrides and clear errors for bad input (never a traceback)."""

import copy

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from whirlrig.rig.cli import main
from whirlrig.base.config import load_rig, load_yaml, rig_from_dict, config_path
from whirlrig.base.errors import ConfigError

CONFIGS = ["flexible_pylon", "rigid_pylon_springs", "gaudemaris_test_case"]


@pytest.mark.parametrize("name", CONFIGS)
def test_packaged_configs_load(name):
    rig = load_rig(name)
    assert rig.name == name
    assert rig.propeller.blades >= 3
    assert rig.pylon.length_m > 0


def test_scientific_notation_is_a_number():
    rig = load_rig("flexible_pylon")
    assert rig.pylon.material.young_Pa == pytest.approx(2.8e9)
    assert isinstance(rig.propeller.blade.material.young_Pa, float)


def test_override_dotted_key():
    rig = load_rig("flexible_pylon", ["pylon.length_m=0.12", "operating.rotor_speed_rpm=1500"])
    assert rig.pylon.length_m == 0.12
    assert rig.operating.rotor_speed_rpm == 1500.0


def raw(name="flexible_pylon"):
    return load_yaml(config_path(name))


def error_of(data, overrides=()):
    with pytest.raises(ConfigError) as ei:
        rig_from_dict(data, "test.yaml", overrides)
    return ei.value


def test_missing_key_is_named():
    d = raw()
    del d["pylon"]["length_m"]
    e = error_of(d)
    assert e.key == "pylon.length_m" and e.missing
    assert "test.yaml" in str(e) and "pylon.length_m" in str(e)


def test_wrong_type_is_named():
    d = raw()
    d["propeller"]["blades"] = "three"
    e = error_of(d)
    assert e.key == "propeller.blades" and "whole number" in e.expected


def test_negative_length_is_named():
    e = error_of(raw(), ["pylon.length_m=-0.1"])
    assert e.key == "pylon.length_m" and "positive" in e.expected


def test_unknown_key_suggests_the_right_one():
    e = error_of(raw(), ["pylon.lenght_m=0.1"])
    assert e.key == "pylon.lenght_m"
    assert "length_m" in str(e) and "did you mean" in str(e)


def test_bad_variant_kind_lists_choices():
    e = error_of(raw(), ["pylon.kind=bamboo"])
    assert e.key == "pylon.kind" and "clamped_tube" in e.expected


def test_cross_check_inner_diameter():
    e = error_of(raw(), ["pylon.inner_diameter_m=0.012"])
    assert e.key == "pylon.inner_diameter_m"


def test_bad_override_syntax():
    with pytest.raises(ConfigError) as ei:
        load_rig("flexible_pylon", ["pylon.length_m"])
    assert "KEY=VALUE" in str(ei.value)


def test_yaml_syntax_error_names_line(tmp_path):
    p = tmp_path / "broken.yaml"
    p.write_text("name: x\npylon: [1, 2\n")
    with pytest.raises(ConfigError) as ei:
        load_rig(p)
    assert "broken.yaml" in str(ei.value) and "line" in str(ei.value)


def test_missing_file_is_clear():
    with pytest.raises(ConfigError) as ei:
        load_rig("no_such_rig.yaml")
    assert "no_such_rig.yaml" in str(ei.value)


def test_cli_reports_config_error_without_traceback(capsys):
    code = main(["rig", "show", "flexible_pylon", "--set", "pylon.length_m=-1"])
    err = capsys.readouterr().err
    assert code == 2
    assert "pylon.length_m" in err and "Traceback" not in err


def _paths(d, prefix=()):
    for k, v in d.items():
        if isinstance(v, dict):
            yield from _paths(v, prefix + (k,))
        else:
            yield prefix + (k,)


BASE = raw()
LEAVES = sorted(_paths(BASE))

junk = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=True, allow_infinity=True),
                 st.text(max_size=8), st.lists(st.integers(), max_size=3), st.dictionaries(st.text(max_size=3), st.integers(), max_size=2))


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(path=st.sampled_from(LEAVES), value=junk, drop=st.booleans())
def test_junk_never_crashes(path, value, drop):
    """Any junk at any key either validates or gives a ConfigError naming a key path; nothing else."""
    d = copy.deepcopy(BASE)
    node = d
    for k in path[:-1]:
        node = node[k]
    if drop:
        node.pop(path[-1])
    else:
        node[path[-1]] = value
    try:
        rig = rig_from_dict(d, "junk.yaml")
    except ConfigError as e:
        assert e.file.startswith("junk.yaml")
        assert e.key
        assert "junk.yaml" in str(e)
    else:
        assert rig.name


@settings(max_examples=100, deadline=None)
@given(text=st.text(max_size=200))
def test_junk_yaml_text_never_crashes(tmp_path_factory, text):
    p = tmp_path_factory.mktemp("y") / "junk.yaml"
    p.write_text(text, encoding="utf-8")
    try:
        load_rig(p)
    except ConfigError as e:
        assert "junk.yaml" in str(e)
