"""What the arms bridge sends, tick by tick, with the times given (no clock involved)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from bow_robot_bridge.command_gate import CommandGate, RejectedCommand

LIMIT = np.full(14, 1.5)


def _u(value: float = 0.3) -> list:
    return [value] + [0.0] * 13


def test_a_command_is_sent_until_its_timeout_then_zero():
    g = CommandGate(LIMIT, timeout=0.2)
    g.arm(0.0)
    g.put(_u(), 1.0)
    assert g.command(1.0)[0] == 0.3 and g.command(1.2)[0] == 0.3  # in force through the timeout...
    assert not np.any(g.command(1.2001))  # ...and zero just after it
    assert g.timeouts == 1
    g.put(_u(0.1), 1.3)
    assert g.command(1.31)[0] == 0.1  # a fresh command is sent again


def test_nothing_is_sent_before_arming_nor_what_came_before_it():
    g = CommandGate(LIMIT, timeout=0.2)
    g.put(_u(), 0.0)
    assert not np.any(g.command(0.05))  # not armed (no fresh state yet)
    g.arm(0.1)
    assert not np.any(g.command(0.12))  # armed, but the command predates the fresh state
    g.put(_u(0.2), 0.13)
    assert g.command(0.14)[0] == 0.2
    g.disarm()  # the state went stale
    assert not np.any(g.command(0.15))
    g.arm(0.16)
    assert not np.any(g.command(0.17))  # the command from before the outage is not resumed


@pytest.mark.parametrize("bad", [[math.nan] + [0.0] * 13, [math.inf] + [0.0] * 13, [0.1] * 13, [0.1] * 15,
                                 [0.0] * 13 + [-1.6]],
                         ids=["nan", "inf", "13", "15", "above_limit"])
def test_a_rejected_command_zeroes_at_once(bad):
    g = CommandGate(LIMIT, timeout=0.2)
    g.arm(0.0)
    g.put(_u(), 1.0)
    with pytest.raises(RejectedCommand):
        g.put(bad, 1.05)
    assert not np.any(g.command(1.05))  # the good command, 50 ms old, is not kept in force
    assert g.rejected == 1 and g.accepted == 1 and g.last_rejection


def test_the_limit_is_per_joint_and_inclusive():
    limit = np.array([1.0] * 7 + [2.0] * 7)
    g = CommandGate(limit, timeout=0.2)
    g.arm(0.0)
    g.put([1.0] * 7 + [-2.0] * 7, 0.1)
    np.testing.assert_array_equal(g.command(0.1), [1.0] * 7 + [-2.0] * 7)
    with pytest.raises(RejectedCommand, match="joint 7"):
        g.put([0.0] * 7 + [2.01] + [0.0] * 6, 0.2)
