"""Parameter studies as data on an executor: V_crit sweeps, stability maps and Monte-Carlo uncertainty.

>>> from whirlrig.rig.studies import RigBase, Parameter, Sweep, make_executor, run_points, sweep_result
>>> study = Sweep(RigBase.load("flexible_pylon"), Parameter(("operating.rotor_speed_rpm",), (1500.0, 2500.0)))
>>> result = sweep_result(study, run_points(study, make_executor(jobs=1)))   # doctest: +SKIP

A study (:mod:`.spec`) holds the base rig, the parameter paths with their values or
distributions, and the model options; an executor (:mod:`.executor`: serial, a local process
pool, a Dask cluster) runs its points (:mod:`.points`) and streams the results back
(:mod:`.run`); :mod:`.uq` adds the Monte-Carlo design and its statistics.
"""

from .executor import Chunk, DaskExecutor, Executor, Lost, PoolExecutor, SerialExecutor, make_executor
from .run import PointsRun, map_result, run_points, sweep_result
from .spec import (Distribution, ModelOptions, MonteCarlo, Parameter, RigBase, StabilityMap, Sweep,
                   UncertainInput)

__all__ = ["Chunk", "DaskExecutor", "Executor", "Lost", "PoolExecutor", "SerialExecutor", "make_executor",
           "PointsRun", "map_result", "run_points", "sweep_result", "Distribution", "ModelOptions", "MonteCarlo",
           "Parameter", "RigBase", "StabilityMap", "Sweep", "UncertainInput"]
