"""Test-session setup shared by every test folder.

The matrices of this project are small (the flexible model's state matrix is 130 x 130):
multi-threaded BLAS only adds contention on a 2-core machine (a 130 x 130 eig took 1.5 s
instead of 18 ms under load). One BLAS thread per process, set before numpy is imported.
"""

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
os.environ.setdefault("MPLBACKEND", "Agg")


# --- fixtures of the driver and hardware-in-the-loop tests (tests/drivers, tests/hil) ---------------
import pytest

from whirlrig.base.device_schema import SIM_SCHEMA, settings
from whirlrig.drivers.rigset import open_rig_devices
from whirlrig.drivers.sim.twin import build_twin_model
from whirlrig.drivers.sim.whirl import CachedModel
from whirlrig.base.config import load_rig, rig_from_dict


@pytest.fixture(scope="session")
def rig():
    # the device and twin tests were written for a twin whose truth is the rig file's own (thesis) model;
    # the packaged rig's twin is the beam model since the campaign's ground test (issue 11): keep theirs
    return load_rig("flexible_pylon", ["sim.truth.pylon_model=as_rig"])


@pytest.fixture(scope="session")
def twin_model(rig):
    """The twin's whirl model, built once (the prediction model if it builds, else the stand-in)."""
    model, source = build_twin_model(rig, settings(SIM_SCHEMA, rig.sim))
    return CachedModel(model)


def _rig_with(rig, **sections):
    """A copy of ``rig`` with some keys replaced, e.g. rig_with(rig, sim={"tach": {...}})."""
    d = rig.to_dict()
    src = d.pop("_source")
    d.pop("_dir", None)

    def merge(a, b):
        for k, v in b.items():
            if isinstance(v, dict) and isinstance(a.get(k), dict):
                merge(a[k], v)
            else:
                a[k] = v

    def strip(x):
        if isinstance(x, dict):
            return {k: strip(v) for k, v in x.items() if v is not None}
        if isinstance(x, list):
            return [strip(v) for v in x]
        return x

    merge(d, sections)
    return rig_from_dict(strip(d), src)


@pytest.fixture(scope="session")
def rig_with():
    """``rig_with(rig, sim={...}, devices={...})``: a modified copy of a rig."""
    return _rig_with


@pytest.fixture
def sim_rig(rig, twin_model):
    """Factory: open the simulated rig's devices; closed at the end of the test."""
    opened = []

    def make(r=None, backend="sim", seed=1, **kw):
        devs = open_rig_devices(r if r is not None else rig, backend=backend, seed=seed,
                                model=kw.pop("model", twin_model), **kw)
        opened.append(devs)
        return devs

    yield make
    for d in opened:
        d.close()
