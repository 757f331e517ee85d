"""Python's garbage collector kept out of the 100 Hz loops' way, and its pauses counted.

A full collection walks every object the process holds: 60–215 ms in the task controller or the QP (~130 000
objects, nearly all of them rclpy's, numpy's and the robot model's, alive from start-up to shutdown), ten or
more control periods in one pause. Objects that live for the whole run need no collecting: :func:`freeze_start_up`
moves them to the permanent generation (:func:`gc.freeze`) once the node is built and again once its start-up
work (the robot model, compiled kernels) is done, so later full collections walk only what was made since.
"""
from __future__ import annotations

import gc
import time

from rclpy.clock import Clock, ClockType
from rclpy.node import Node

START_UP = 5.0  # [s] after the node is built: the robot model and kernels have loaded


class GcPauses:
    """The collector's pauses in this process: how many full (oldest-generation) collections, the longest
    pause of any collection [s]."""

    def __init__(self):
        self.full, self.worst = 0, 0.0
        self._t = None
        gc.callbacks.append(self._on_gc)

    def _on_gc(self, phase: str, info: dict) -> None:
        if phase == "start":
            self._t = time.perf_counter()
            return
        if self._t is not None:
            self.worst = max(self.worst, time.perf_counter() - self._t)
        if info["generation"] == 2:
            self.full += 1

    def values(self) -> dict:
        """The counts for a ``/diagnostics`` status."""
        return {"gc_full_collections": self.full, "gc_worst_pause_ms": f"{self.worst * 1e3:.2f}"}


_pauses: GcPauses | None = None


def pauses() -> GcPauses:
    """This process's one :class:`GcPauses`, made on first use."""
    global _pauses
    if _pauses is None:
        _pauses = GcPauses()
    return _pauses


def freeze_start_up(node: Node, start_up: float = START_UP) -> None:
    """Collect and freeze what the built ``node``'s process holds, then freeze again ``start_up`` [s] (steady
    clock) later. The second time without a collection: a freeze costs microseconds, a collection then could
    land in a control tick, and what start-up left as garbage is small."""
    gc.collect()
    gc.freeze()
    pauses()  # counted from here on, the start-up collection above left out

    def again():
        timer.cancel()
        node.destroy_timer(timer)
        gc.freeze()

    timer = node.create_timer(start_up, again, clock=Clock(clock_type=ClockType.STEADY_TIME))
