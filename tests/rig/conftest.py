"""Fixtures shared by the rig tests: one default-plan dry run that several test files only read."""

from __future__ import annotations

import io
from contextlib import redirect_stderr, redirect_stdout
from types import SimpleNamespace

import pytest

from whirlrig.rig.cli import main as whirl

#: the default plan (with its ground test and model update) from 11 m/s with shorter windows and a 50 ms tick:
#: the ground test, the update, a few tunnel steps and the onset trip, in about 40 s
DRY_RUN_SHORT = ["--set", "plan.tunnel.steps.range.start_m_s=11.0", "--set", "plan.acquisition.dwell_s=20",
                 "--set", "plan.safety.tick_s=0.05", "--set", "plan.tunnel.settle_time_s=3"]


@pytest.fixture(scope="session")
def default_dry_run(tmp_path_factory):
    """``whirl run demonstrator --backend sim --fast --record --rrd --json`` once, for every test that only reads
    its outputs (exit code, stdout, stderr, the MCAP recording, the rerun stream): ``test_run_cli.py`` checks the
    campaign and its console, ``test_foxglove.py`` the recording's format."""
    d = tmp_path_factory.mktemp("dry_run")
    rec, rrd = d / "dry.mcap", d / "dry.rrd"
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        rc = whirl(["run", "demonstrator", "--rig", "flexible_pylon", "--backend", "sim", "--fast", "--seed", "1",
                    "--record", str(rec), "--rrd", str(rrd), "--status-every", "30", "--json", *DRY_RUN_SHORT])
    return SimpleNamespace(rc=rc, out=out.getvalue(), err=err.getvalue(), rec=rec, rrd=rrd)
