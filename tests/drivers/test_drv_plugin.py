"""An open device set: an out-of-tree plug-in adds a device backend with its own URL scheme.

The plug-in (``tests/plugins/whirl_fakedaq``, a package of its own with a ``pyproject.toml``) is a fake
analog DAQ board reading accelerometers, ``fakedaq://``, declared through the entry-point group
``whirlrig.drivers``. It is installed as pip installs a wheel into a target folder: its package plus
a ``.dist-info`` with its ``entry_points.txt`` (read from its ``pyproject.toml``), in a folder that
only the test puts on the path (an offline machine has no build backend for ``pip install`` here).
No module of whirl-rig is edited for it: the registry finds it, the rig file's schema lets its
scheme through, ``whirl devices`` lists it, and ``whirl run`` runs a short simulated campaign
through its code (its simulated-device mode samples the digital twin).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from whirlrig.base.config import load_rig
from whirlrig.base.errors import ConfigError
from whirlrig.rig.cli import main as whirl
from whirlrig.rig.recording import RecordingReader

PLUGIN = Path(__file__).resolve().parents[1] / "plugins" / "whirl_fakedaq"
URL = "fakedaq://Dev1/ai0:3?mv_per_g=1000"
#: the demonstrator cut to two short steps at 7 and 7.5 m/s (below V_crit: the plan is done), without the ground test
#: (the scenario this was written for, before the default campaign began with one: issue 11); a 50 ms tick (the loop's
#: period: the plug-in's samples and the assessments do not depend on it)
SHORT_PLAN = ["ground_test.enabled=false", "tunnel.steps.range.start_m_s=7.0", "tunnel.steps.range.stop_m_s=7.5", "acquisition.dwell_s=10",
              "tunnel.settle_time_s=2", "rotor.settle_time_s=1", "safety.rest_timeout_s=20", "safety.tick_s=0.05"]

#: rigid blades for the prediction and the twin (3 s less than the 65-DOF flexible-blade model)
RIGID_BLADES = "model.shape_functions={in_plane_h: 0, traction_w: 0, out_of_plane_v: 0, torsion_t: 0}"


def install(src: Path, target: Path) -> Path:
    """Install the plug-in's package and its distribution metadata into ``target`` (``pip --target``'s layout)."""
    project = tomllib.loads((src / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    name, version = project["name"], project["version"]
    for pkg in (p for p in src.iterdir() if (p / "__init__.py").is_file()):
        shutil.copytree(pkg, target / pkg.name, ignore=shutil.ignore_patterns("__pycache__"))
    info = target / f"{name.replace('-', '_')}-{version}.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: {version}\n", encoding="utf-8")
    groups = project.get("entry-points", {})
    (info / "entry_points.txt").write_text("".join(
        f"[{group}]\n" + "".join(f"{k} = {v}\n" for k, v in eps.items()) + "\n" for group, eps in groups.items()),
        encoding="utf-8")
    (info / "INSTALLER").write_text("whirl-rig tests\n", encoding="utf-8")
    (info / "RECORD").write_text("", encoding="utf-8")
    return target


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    return install(PLUGIN, tmp_path_factory.mktemp("site"))


@pytest.fixture
def on_path(site, monkeypatch):
    monkeypatch.syspath_prepend(str(site))
    yield site
    for mod in [m for m in sys.modules if m.startswith("whirl_fakedaq")]:
        del sys.modules[mod]


def test_the_registry_finds_the_plugin_and_checks_its_scheme(on_path):
    from whirlrig.drivers.registry import backend_class, known_schemes
    from whirlrig.drivers.rigset import check_device_urls

    assert known_schemes("accel") == ["can", "fakedaq", "sim"] and "fakedaq" not in known_schemes("pwm")
    assert backend_class("accel", "fakedaq").__module__ == "whirl_fakedaq"
    check_device_urls(load_rig("flexible_pylon", [f"devices.accel.url={URL}"]))
    with pytest.raises(ConfigError, match=r"flexible_pylon.yaml.*key 'devices.accel.url': expected a device URL whose "
                                          r"scheme is one of sim, can, fakedaq for accel.*did you mean 'fakedaq://'\?"):
        check_device_urls(load_rig("flexible_pylon", ["devices.accel.url=fakedac://Dev1/ai0:3"]))


def test_whirl_devices_lists_and_streams_the_plugin(on_path, capsys):
    assert whirl(["devices", "flexible_pylon", "--set", f"devices.accel.url={URL}", "--rpm", "2000",
                  "--seconds", "4", "--tap", "2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    accel = next(d for d in out["devices"] if d["name"] == "accel")
    assert accel == {"name": "accel", "kind": "accel", "url": URL, "backend": "fakedaq", "class": "FakeDaqAccelerometers"}
    assert out["readings"][-1]["accel_samples"] > 100 and out["readings"][-1]["pitch_acc_rms_rad_s2"] > 0
    assert out["health"]["accel"]["frames_ok"] > 1000 and out["health"]["accel"]["lost_samples"] == 0


def test_a_simulated_campaign_runs_through_the_plugin(site, tmp_path):
    rec = tmp_path / "plugin.mcap"
    argv = [sys.executable, "-m", "whirlrig.rig.cli", "run", "demonstrator", "--rig", "flexible_pylon", "--backend",
            "sim", "--fast", "--seed", "2", "--record", str(rec), "--status-every", "0", "--json",
            "--set", f"devices.accel.url={URL}", "--set", RIGID_BLADES, *(f"--set=plan.{o}" for o in SHORT_PLAN)]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (str(site), os.environ.get("PYTHONPATH")) if p))
    proc = subprocess.run(argv, capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    assert summary["outcome"] == "done" and summary["steps_assessed"] == 2 and summary["lost"] == 0
    for step in summary["steps"]:                          # every step identified on the plug-in's data
        back = next(m for m in step["modes"] if m["name"] == "backward")
        assert back["frequency_hz"] == pytest.approx(back["predicted_frequency_hz"], rel=0.05), step
    rd = RecordingReader(rec)
    assert "whirl_fakedaq.FakeDaqAccelerometers" in rd.metadata["devices"]["accel"]
    assert URL in rd.metadata["devices"]["accel"] and "sim://" in rd.metadata["devices"]["pwm"]
    assert {"pitch_acc_rad_s2", "ai0_m_s2", "ai3_m_s2"} <= set(rd.channel_fields("/accel"))
