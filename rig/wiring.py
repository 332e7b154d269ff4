"""The wiring of one run, in one function: rig + plan + open devices -> a :class:`Runner`.

``whirl run`` (and later a library ``build_session(rig, plan, backend)``) calls
:func:`build_runner`; everything else of a run follows from the procedure and
the bus: the sinks (recorder, live view, console) are handed to the runner, which
subscribes them to the acquisition bus behind threaded sinks.
"""

from __future__ import annotations

from typing import Any

__all__ = ["build_runner", "speed_loop_for"]


def speed_loop_for(devs):
    """The rotor-speed PI loop of the rig, with the twin's motor map as feed-forward when simulated."""
    from ..drivers.speed_control import RotorSpeedControl, duty_map_from_motor

    ff = None
    twin = devs.twin
    if twin is not None and hasattr(twin, "motor_constants"):
        ff = duty_map_from_motor(twin.motor_constants, float(twin.pwm_cfg.supply_V))
    return RotorSpeedControl(devs.pwm, devs.tach, devs.clock, feedforward=ff)


def build_runner(rig, plan, devs, *, recorder=None, live=None, display=None, operator=None, pace=None,
                 max_duration_s: float | None = None, signals: Any = None, sinks=(), predictor=None):
    """The runner of ``plan`` on the open devices ``devs`` of ``rig``.

    Parameters
    ----------
    rig : validated rig (``load_rig``)
    plan : Plan
    devs : RigDevices (``open_rig_devices``)
    recorder, live, display, operator : the run's sinks and operator input (optional)
    pace : a real clock to pace simulated time at wall speed (optional)
    max_duration_s : run watchdog (optional)
    signals : the CLI's :class:`~whirlrig.base.signals.SignalLatch` (optional)
    sinks : more (name, consumer) bus sinks (optional)
    predictor : ``ComputePrediction -> PredictionSummary`` (default: the rig's whirl prediction with its taps
        sized in force, which also answers the ground test's model update: ``CampaignModel``)
    """
    from ..procedures.assess import Assessor
    from ..procedures.campaign_model import CampaignModel
    from ..procedures.machine import ProcedureMachine
    from ..procedures.runner import Runner

    manual = str(devs.urls.get("tunnel", "")).startswith("manual://")
    machine = ProcedureMachine(plan, manual_tunnel=manual)
    assessor = Assessor(plan, rotation=rig.operating.rotation, air_density_kg_m3=rig.air.density_kg_m3)
    return Runner(machine, devs, clock=devs.clock, speed_loop=speed_loop_for(devs), recorder=recorder, live=live,
                  assessor=assessor, predictor=predictor or CampaignModel(rig, plan), operator=operator,
                  display=display, pace=pace, max_duration_s=max_duration_s, signals=signals, sinks=sinks)
