"""Adapters that let the console display and the live view subscribe to the acquisition bus.

The runner pushes into no sink: it publishes samples and :class:`~whirlrig.base.bus.Record`
items (events, state, status, windows, assessments, the prediction) on the bus, and each
sink reads what it needs from there, behind a :class:`~whirlrig.base.bus.ThreadedSink`
(a blocked terminal or a slow viewer never stalls the safety loop). The recorder's
adapter is :class:`~whirlrig.base.bus.RecorderSink`.
"""

from __future__ import annotations

from typing import Any

from ..base.bus import PROCEDURE_TOPICS, Record

__all__ = ["DisplaySink", "LiveSink", "PREDICTION_ATTACHMENT", "UPDATED_PREDICTION_ATTACHMENT", "UPDATED_RIG_ATTACHMENT"]

#: Attachment name of the prediction in a recording.
PREDICTION_ATTACHMENT = "prediction.json"
#: The prediction of the structural model the ground test updated, and the updated rig (issue 11).
UPDATED_PREDICTION_ATTACHMENT = "prediction.updated.json"
UPDATED_RIG_ATTACHMENT = "rig.updated.yaml"


class DisplaySink:
    """Events and status lines to a :class:`~whirlrig.procedures.display.StatusDisplay`."""

    def __init__(self, display: Any):
        self.display = display

    def __call__(self, item: Any) -> None:
        if not isinstance(item, Record) or item.payload is None:
            return
        if item.topic == PROCEDURE_TOPICS["events"]:
            self.display.on_event(item.payload)
        elif item.topic == PROCEDURE_TOPICS["status"]:
            self.display.update(item.payload)


class LiveSink:
    """Samples, events, the prediction and the assessments to a live view
    (``__call__``, ``on_event``, ``set_prediction``, ``add_assessment``, ``close``; rig/live.py)."""

    def __init__(self, live: Any, fields=None):
        self.live = live
        if fields is not None and hasattr(live, "set_fields"):
            live.set_fields(fields)

    def __call__(self, item: Any) -> None:
        if not isinstance(item, Record):
            self.live(item)
            return
        if item.payload is None:
            return
        if item.topic == PROCEDURE_TOPICS["events"]:
            self.live.on_event(item.payload)
        elif item.topic == PROCEDURE_TOPICS["assessment"]:
            self.live.add_assessment(item.payload)
        elif item.kind == "attachment" and item.topic in (PREDICTION_ATTACHMENT, UPDATED_PREDICTION_ATTACHMENT):
            self.live.set_prediction(item.payload)

    def close(self) -> None:
        self.live.close()
