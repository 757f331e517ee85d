"""The ``main()`` of every node: the Jazzy init/spin/shutdown idiom, one clear line for bad parameters."""
from __future__ import annotations

import faulthandler
import signal
import sys

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException

from bow_cloth_control.executor import LeanExecutor
from bow_cloth_control.gc_pauses import freeze_start_up
from bow_cloth_control.node_params import ParameterError


def run(node_class, name: str, args=None) -> int:
    """Build ``node_class()`` and spin it until SIGINT/SIGTERM; exit 2 with one line on a bad parameter."""
    # SIGUSR1 prints every thread's stack: what a process that does not leave on SIGTERM is stuck in
    faulthandler.register(signal.SIGUSR1, all_threads=True)
    rclpy.init(args=args)
    node = executor = None
    try:
        node = node_class()
        freeze_start_up(node)
        # a signal's shutdown can land while the executor fills its wait set and never wake it (seen 1 in ~16
        # SIGTERMs of a loaded fake BOW, which has no timer of its own): a 1 s wall-clock tick wakes it to see
        node.create_timer(1.0, lambda: None, clock=Clock(clock_type=ClockType.STEADY_TIME))
        executor = LeanExecutor()
        executor.add_node(node)
        executor.spin()
    except ParameterError as err:
        print(f"{name}: {err}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if rclpy.ok():
            raise
        # a signal arrived while the node was being built: its context is gone, nothing to report
    finally:
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
