"""The collector kept out of the control loops' way: what a node's process holds after start-up is frozen, and
full collections are counted."""
from __future__ import annotations

import gc

import pytest
from conftest import spin_until
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from bow_cloth_control import gc_pauses


@pytest.fixture
def unfrozen():
    """This test process's objects back in the collector's generations afterwards."""
    gc.unfreeze()
    try:
        yield
    finally:
        gc.unfreeze()


def test_start_up_objects_are_frozen_twice(ros_context, unfrozen):
    node = Node("gc_probe", context=ros_context)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(node)
    def collected(obj) -> bool:  # in one of the collector's generations, not frozen
        return any(o is obj for o in gc.get_objects())

    try:
        assert collected(node)
        timers = len(list(node.timers))
        gc_pauses.freeze_start_up(node, start_up=0.2)
        assert not collected(node) and not gc.get_objects(generation=2) and gc.get_freeze_count() > 0
        late = [[i] for i in range(5000)]  # made during start-up: frozen by the second freeze
        assert collected(late)
        assert spin_until(ex, lambda: len(list(node.timers)) == timers, 5.0), "the second freeze never came"
        assert not collected(late) and not collected(late[-1])
    finally:
        ex.shutdown()
        node.destroy_node()


def test_full_collections_and_the_worst_pause_are_counted():
    p = gc_pauses.pauses()
    assert gc_pauses.pauses() is p  # one watch for the process
    full = p.full
    gc.collect(0)
    gc.collect(1)
    assert p.full == full
    gc.collect()
    assert p.full == full + 1 and p.worst > 0.0
    values = p.values()
    assert values["gc_full_collections"] == full + 1 and float(values["gc_worst_pause_ms"]) == pytest.approx(
        p.worst * 1e3, abs=0.01)
