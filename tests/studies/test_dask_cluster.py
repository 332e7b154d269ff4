"""Studies on a real Dask cluster: a ``distributed.LocalCluster`` with two worker processes, reached by
``--cluster tcp://HOST:PORT`` as a remote one would be; the scheduler re-runs the points of a worker
that dies; an address where no scheduler answers gets one clear line and exit 2."""

import json
import socket

import pytest
import study_faults

from whirlrig.rig.cli import main
from whirlrig.rig.studies import Chunk, DaskExecutor, Lost
from whirlrig.rig.studies.executor import CONNECT_TIMEOUT_S

distributed = pytest.importorskip("distributed")


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=50) as c:
        yield c


def test_sweep_on_the_cluster_equals_the_local_run(capsys, cluster):
    argv = ["sweep", "flexible_pylon", "--rigid-blades", "--param", "operating.rotor_speed_rpm=1800:2400:200",
            "--v-step", "0.5", "--json"]
    assert main(argv + ["--jobs", "1"]) == 0
    local = json.loads(capsys.readouterr().out)
    assert main(argv + ["--cluster", cluster.scheduler_address]) == 0
    remote = json.loads(capsys.readouterr().out)
    assert remote["study"]["engine"]["engine"] == "dask" and remote["study"]["engine"]["workers"] == 2
    assert remote["v_crit_m_s"] == local["v_crit_m_s"] and remote["study"]["done"] == 4
    assert remote["rotor_speed_rpm_per_point"] == [1800.0, 2000.0, 2200.0, 2400.0]


def test_the_cluster_reruns_the_points_of_a_dead_worker(cluster, tmp_path):
    items = [{"x": i} for i in range(4)]
    items[1]["die"] = f"once:{tmp_path / 'died'}"
    chunks = [Chunk("echo", (), (i,), (item,)) for i, item in enumerate(items)]
    with DaskExecutor(cluster.scheduler_address) as ex:
        got = {c.indices[0]: r for c, r in ex.run(study_faults.echo, chunks)}
    assert (tmp_path / "died").exists()
    assert sorted(got) == [0, 1, 2, 3] and not any(isinstance(r, Lost) for r in got.values())
    assert [got[i][0]["x"] for i in range(4)] == [0, 1, 2, 3]


def test_a_cluster_address_that_does_not_answer(capsys):
    with socket.socket() as s:            # a port nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    assert CONNECT_TIMEOUT_S <= 5.0        # the answer comes within 10 s: 5 s of waiting plus the import
    code = main(["sweep", "flexible_pylon", "--rigid-blades", "--param", "pylon.length_m=0.1:0.12:0.01",
                 "--cluster", f"tcp://127.0.0.1:{port}"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and f"tcp://127.0.0.1:{port}" in err[0] and "answering within 5 s" in err[0]
