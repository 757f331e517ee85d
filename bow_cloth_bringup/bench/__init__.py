"""Benchmarks (``bow-cloth bench NAME``): each returns a dict of figures, which the CLI prints as one JSON line.

The registry names each benchmark's module without importing it: the benchmarks load rclpy, pybullet and
numba (~1.5 s), and ``bow-cloth --help`` lists them.
"""
from __future__ import annotations

import importlib
from typing import Callable

# name -> (module in this package, function, what it measures)
BENCHMARKS = {
    "fake-bow": ("sim", "fake_bow", "fake BOW without the sheet: physics step, real-time factors with and without "
                 "the camera"),
    "cloth": ("sim", "cloth", "the sheet's solver against pybullet's soft body; the fake BOW with the sheet and "
              "the person"),
    "perception": ("perception", "perception", "hand extraction on fake-BOW frames against ground truth"),
    "controller": ("controller", "controller", "one control step (kinematics, task law, QP) against a reference"),
    "planner": ("planner", "planner", "eq. 4: a V evaluation, a cell optimisation, table lookups"),
    "cotransport": ("graph", "cotransport", "the whole graph on the backwards turn, one process and processes"),
    "soak": ("graph", "soak", "the whole graph for 30 min of sim time: memory and latency over the run"),
    "killed-reader": ("middleware", "killed_reader", "a SIGKILLed image reader, 25 times: do the others still get "
                      "the images?"),
}


def load(name: str) -> Callable[..., dict]:
    """The benchmark function ``name`` (a key of :data:`BENCHMARKS`)."""
    module, function, _ = BENCHMARKS[name]
    return getattr(importlib.import_module(f"{__name__}.{module}"), function)
