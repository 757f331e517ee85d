"""LeanExecutor against rclpy's SingleThreadedExecutor: the same callbacks, in the same order, for the same
entities, as they come and go; services, futures, coroutines, sim time, errors and shutdown."""
from __future__ import annotations

import threading
import time

import pytest
import rclpy.clock
from conftest import spin_until
from rcl_interfaces.srv import GetParameters
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.clock import ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSPolicyKind, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Int32

from bow_cloth_control.executor import LeanExecutor
from bow_cloth_control.ros_io import time_msg

EXECUTORS = [SingleThreadedExecutor, LeanExecutor]


def _pubsub(ctx, executor_class):
    ex = executor_class(context=ctx)
    pub_node, sub_node = Node("talker", context=ctx), Node("listener", context=ctx)
    ex.add_node(pub_node)
    ex.add_node(sub_node)
    return ex, pub_node, sub_node


def _wait_matched(ex, pub, n=1):
    assert spin_until(ex, lambda: pub.get_subscription_count() >= n, 10.0)


def _run(ctx, executor_class):
    """A script of entities coming and going; returns what each callback saw, in order."""
    ex, a, b = _pubsub(ctx, executor_class)
    seen = []
    pub = a.create_publisher(Int32, "numbers", 50)
    sub1 = b.create_subscription(Int32, "numbers", lambda m: seen.append(("one", m.data)), 50)
    _wait_matched(ex, pub)
    for i in range(5):
        pub.publish(Int32(data=i))
    assert spin_until(ex, lambda: len(seen) >= 5, 5.0)
    # a second subscription made while the executor has its wait set: it must be waited on too
    b.create_subscription(Int32, "numbers", lambda m, info: seen.append(("two", m.data, info is not None)), 50)
    _wait_matched(ex, pub, 2)
    pub.publish(Int32(data=10))
    assert spin_until(ex, lambda: len(seen) >= 7, 5.0)
    # a destroyed subscription must not be called again
    b.destroy_subscription(sub1)
    pub.publish(Int32(data=20))
    assert spin_until(ex, lambda: len(seen) >= 8, 5.0)
    # a one-shot timer that destroys itself from its own callback, on the steady clock
    fired = []

    def once():
        fired.append(1)
        b.destroy_timer(tmr)
    tmr = b.create_timer(0.02, once, clock=rclpy.clock.Clock(clock_type=ClockType.STEADY_TIME))
    spin_until(ex, lambda: False, 0.3)
    seen.append(("timer", len(fired)))
    ex.shutdown()
    a.destroy_node()
    b.destroy_node()
    return sorted(seen[:5]) + sorted(seen[5:7]) + seen[7:]


def test_the_same_callbacks_as_rclpys_executor(ros_context):
    reference = _run(ros_context, SingleThreadedExecutor)
    lean = _run(ros_context, LeanExecutor)
    assert lean == reference
    assert reference[:5] == [("one", i) for i in range(5)]
    assert reference[-1] == ("timer", 1)


@pytest.mark.parametrize("executor_class", EXECUTORS)
def test_parameter_service_future_and_coroutine(ros_context, executor_class):
    """``ros2 param set``'s path (a parameter service answering a client's future) and a coroutine service
    callback that awaits a client of its own."""
    ex, a, b = _pubsub(ros_context, executor_class)
    a.declare_parameter("gain", 1.0)
    client = AsyncParameterClient(b, "talker")
    assert client.wait_for_services(timeout_sec=10.0) or spin_until(ex, client.services_are_ready, 10.0)
    future = client.set_parameters([Parameter("gain", value=2.5)])
    ex.spin_until_future_complete(future, timeout_sec=10.0)
    assert future.done() and future.result().results[0].successful
    assert a.get_parameter("gain").value == 2.5

    # the service holds b's default (mutually exclusive) group while it awaits: the client needs its own
    inner = b.create_client(GetParameters, "/talker/get_parameters", callback_group=ReentrantCallbackGroup())

    async def relay(request, response):
        answer = await inner.call_async(GetParameters.Request(names=["gain"]))
        response.values = answer.values
        return response
    b.create_service(GetParameters, "relay", relay)
    outer = a.create_client(GetParameters, "/relay")
    assert outer.wait_for_service(timeout_sec=10.0)
    future = outer.call_async(GetParameters.Request(names=["gain"]))
    ex.spin_until_future_complete(future, timeout_sec=10.0)
    assert future.done() and future.result().values[0].double_value == 2.5
    ex.shutdown()


@pytest.mark.parametrize("executor_class", EXECUTORS)
def test_sim_time_timer_counts_clock_ticks(ros_context, executor_class):
    ex = executor_class(context=ros_context)
    clock_node = Node("clock", context=ros_context)
    timed = Node("timed", context=ros_context, parameter_overrides=[Parameter("use_sim_time", value=True)])
    ex.add_node(clock_node)
    ex.add_node(timed)
    pub = clock_node.create_publisher(Clock, "/clock", 10)
    ticks = []
    timed.create_timer(0.01, lambda: ticks.append(timed.get_clock().now().nanoseconds))
    _wait_matched(ex, pub)
    for k in range(1, 101):  # 0.5 s of sim time in 5-ms steps, each one spun through
        pub.publish(Clock(clock=time_msg(0.005 * k)))
        spin_until(ex, lambda: timed.get_clock().now().nanoseconds >= int(5e6 * k), 2.0, step=0.002)
        for _ in range(3):
            ex.spin_once(timeout_sec=0.0)
    assert len(ticks) == 50  # a 10-ms timer over 0.5 s of sim time: once every other step
    assert all(t2 > t1 for t1, t2 in zip(ticks, ticks[1:]))
    ex.shutdown()


@pytest.mark.parametrize("executor_class", EXECUTORS)
def test_incompatible_qos_is_reported(ros_context, executor_class):
    """QoS events, which LeanExecutor waits on less often, still reach their callbacks."""
    ex, a, b = _pubsub(ros_context, executor_class)
    events = []
    a.create_publisher(Int32, "numbers", QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
    b.create_subscription(Int32, "numbers", lambda m: None, QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE),
                          event_callbacks=SubscriptionEventCallbacks(incompatible_qos=events.append))
    assert spin_until(ex, lambda: events, 10.0)
    assert events[0].last_policy_kind == QoSPolicyKind.RELIABILITY
    ex.shutdown()


@pytest.mark.parametrize("executor_class", EXECUTORS)
def test_callback_error_leaves_spin_once(ros_context, executor_class):
    ex, a, b = _pubsub(ros_context, executor_class)
    pub = a.create_publisher(Int32, "boom", 10)

    def explode(msg):
        raise RuntimeError(f"bad {msg.data}")
    b.create_subscription(Int32, "boom", explode, 10)
    _wait_matched(ex, pub)
    pub.publish(Int32(data=3))
    with pytest.raises(RuntimeError, match="bad 3"):
        spin_until(ex, lambda: False, 5.0)
    ex.shutdown()


def test_removed_node_is_not_called_and_shutdown_from_another_thread(ros_context):
    ex, a, b = _pubsub(ros_context, LeanExecutor)
    seen = []
    pub = a.create_publisher(Int32, "numbers", 10)
    b.create_subscription(Int32, "numbers", lambda m: seen.append(m.data), 10)
    _wait_matched(ex, pub)
    spinner = threading.Thread(target=ex.spin, daemon=True)
    spinner.start()
    pub.publish(Int32(data=1))
    deadline = time.monotonic() + 5.0
    while not seen and time.monotonic() < deadline:
        time.sleep(0.01)
    assert seen == [1]
    ex.remove_node(b)
    time.sleep(0.1)  # the spinning thread drops b's handles at its next wait
    b.destroy_node()  # must neither block nor crash the spinning thread
    pub.publish(Int32(data=2))
    time.sleep(0.2)
    assert seen == [1]
    t0 = time.monotonic()
    ex.shutdown(timeout_sec=5.0)
    spinner.join(timeout=5.0)
    assert not spinner.is_alive() and time.monotonic() - t0 < 5.0
    a.destroy_node()
