"""procedures: the tunnel campaign as data and as a tick-driven state machine.

* :mod:`~whirlrig.procedures.plan` - the test plan (YAML schema and loader, ``procedures/plans/*.yaml``);
* :mod:`~whirlrig.procedures.machine` - the states, the transition table (data) and ``tick(now, obs) -> commands``;
* :mod:`~whirlrig.procedures.interlocks` - the safety interlocks (trip, reset with hysteresis, reason);
* :mod:`~whirlrig.procedures.commands` - the messages between the machine and the runner;
* :mod:`~whirlrig.procedures.events` - every transition, command, interlock and operator action;
* :mod:`~whirlrig.procedures.runner` - drives the devices from the machine's commands (the only code that
  touches devices), with :mod:`~whirlrig.procedures.assess`, :mod:`~whirlrig.procedures.operator` and
  :mod:`~whirlrig.procedures.display`;
* :mod:`~whirlrig.procedures.safestop` - the motor-off sequence (first and alone, on every way out);
* :mod:`~whirlrig.procedures.health` - sensor activity for the frozen-sensor interlock;
* :mod:`~whirlrig.procedures.sinks` - the console and live view as bus sinks.

Nothing here touches hardware at import time.
"""

__all__ = ["plan", "machine", "interlocks", "commands", "events", "runner", "assess", "operator", "display",
           "safestop", "health", "sinks"]
