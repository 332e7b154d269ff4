"""The executors: the local pool gives the serial results, streams them, survives dying workers (retrying
their points and naming the ones lost) and an interrupted study keeps the points already done."""

import json

import pytest
import study_faults

from whirlrig.rig.cli import main
from whirlrig.rig.studies import Chunk, Lost, ModelOptions, Parameter, PoolExecutor, RigBase, SerialExecutor, Sweep
from whirlrig.rig.studies import run as study_run
from whirlrig.rig.studies import run_points, sweep_result

LENGTHS = "pylon.length_m=0.09:0.12:0.01"       # 0.09, 0.10, 0.11, 0.12


@pytest.fixture
def sweep():
    return Sweep(RigBase.load("flexible_pylon"), Parameter.from_spec(LENGTHS, "--param"),
                 ModelOptions(rigid_blades=True, v_step_m_s=0.5))


def chunks(items):
    return [Chunk("echo", (), (i,), (item,)) for i, item in enumerate(items)]


def test_pool_gives_the_serial_results(sweep):
    serial = sweep_result(sweep, run_points(sweep, SerialExecutor()))
    pooled_run = run_points(sweep, PoolExecutor(2))
    pooled = sweep_result(sweep, pooled_run)
    assert pooled_run.engine == {"engine": "local-pool", "workers": 2}
    assert pooled["v_crit_m_s"] == serial["v_crit_m_s"]      # bit for bit: the same arithmetic per point
    assert pooled["backward_max_real_part_1_s"] == serial["backward_max_real_part_1_s"]
    assert pooled["study"]["done"] == 4 and not pooled["study"]["lost"]


def test_a_worker_that_dies_once_has_its_points_rerun(tmp_path):
    items = [{"x": i} for i in range(6)]
    items[2]["die"] = f"once:{tmp_path / 'died'}"
    with PoolExecutor(2) as ex:
        got = {c.indices[0]: r for c, r in ex.run(study_faults.echo, chunks(items))}
        assert ex.restarts == 1
    assert sorted(got) == list(range(6))
    assert all(not isinstance(r, Lost) and r[0]["x"] == i for i, r in got.items())
    assert (tmp_path / "died").exists()


def test_a_point_that_kills_every_worker_is_lost_and_named():
    items = [{"x": i} for i in range(4)]
    items[1]["die"] = "always"
    with PoolExecutor(2, max_attempts=2) as ex:
        got = {c.indices[0]: r for c, r in ex.run(study_faults.echo, chunks(items))}
    assert isinstance(got[1], Lost) and got[1].attempts == 2
    assert [got[i][0]["x"] for i in (0, 2, 3)] == [0, 2, 3]   # the innocent points, re-run in isolation


def test_cli_sweep_names_the_lost_point_keeps_the_others_and_exits_2(capsys, monkeypatch):
    monkeypatch.setitem(study_run.EVALUATE, "fn", study_faults.die_at_length)
    code = main(["sweep", "flexible_pylon", "--rigid-blades", "--param", LENGTHS, "--v-step", "0.5", "--jobs", "2",
                 "--json"])
    cap = capsys.readouterr()
    assert code == 2
    err = [ln for ln in cap.err.splitlines() if ln.strip()]
    assert len(err) == 1 and "1 of 4 points lost" in err[0] and "pylon.length_m=0.1" in err[0]
    d = json.loads(cap.out)
    assert d["v_crit_m_s"][1] is None and d["study"]["lost"].keys() == {"1"}
    assert all(d["backward_max_real_part_1_s"][i] is not None for i in (0, 2, 3))


def test_an_interrupted_study_keeps_the_points_done(capsys, monkeypatch, sweep):
    monkeypatch.setitem(study_run.EVALUATE, "fn", study_faults.interrupt_at_length)
    run = run_points(sweep, SerialExecutor())
    assert run.interrupted and run.done == 1 and run.results[0] is not None
    code = main(["sweep", "flexible_pylon", "--rigid-blades", "--param", LENGTHS, "--v-step", "0.5", "--jobs", "1",
                 "--json"])
    cap = capsys.readouterr()
    assert code == 130
    assert "interrupted: 1 of 4 points done" in cap.err
    d = json.loads(cap.out)
    assert d["study"]["interrupted"] and d["backward_max_real_part_1_s"][0] is not None
