"""Topic names are relative, so a namespace moves a robot's whole graph: two fake BOWs side by side, each
driven through its own namespace, without cross-talk."""
from __future__ import annotations

import numpy as np
from conftest import spin_until
from geometry_msgs.msg import TwistStamped
from rclpy.node import Node
from rclpy.parameter import Parameter

from bow_cloth_control import interface as bow
from bow_cloth_control import ros_io
from bow_cloth_control.executor import LeanExecutor
from bow_sim_bridge.fake_bow_node import FakeBow


class Driver(Node):
    """In one robot's namespace: its odometry and joint states, its base and arm commands."""

    def __init__(self, context, namespace: str):
        super().__init__("driver", context=context, namespace=namespace)
        self.odom, self.joints = [], []
        for t, store in ((bow.ODOM, self.odom), (bow.JOINT_STATES, self.joints)):
            self.create_subscription(ros_io.msg_class(t), t.relative, store.append, ros_io.qos(t))
        self.cmd_vel = self.create_publisher(TwistStamped, bow.CMD_VEL.relative, ros_io.qos(bow.CMD_VEL))
        self.arm = self.create_publisher(ros_io.msg_class(bow.ARM_VELOCITY_COMMAND), bow.ARM_VELOCITY_COMMAND.relative,
                                         ros_io.qos(bow.ARM_VELOCITY_COMMAND))


def test_two_namespaced_fake_bows_run_side_by_side_without_cross_talk(ros_context):
    ex = LeanExecutor(context=ros_context)
    params = [Parameter("real_time_factor", value=2.0), Parameter("camera_rate", value=0.0),
              Parameter("cloth", value=False)]
    sims = {ns: FakeBow(context=ros_context, namespace=ns, parameter_overrides=params) for ns in ("/bow1", "/bow2")}
    drivers = {ns: Driver(ros_context, ns) for ns in sims}
    nodes = [*sims.values(), *drivers.values()]
    for n in nodes:
        ex.add_node(n)
    try:
        # each robot's topics exist under its namespace only, and each driver is matched with one robot alone
        assert spin_until(ex, lambda: all(d.odom and d.cmd_vel.get_subscription_count() == 1
                                          and d.arm.get_subscription_count() == 1 for d in drivers.values()), 10.0)
        names = {name for name, _ in drivers["/bow1"].get_topic_names_and_types()}
        for ns in sims:
            assert {f"{ns}/joint_states", f"{ns}/odom", f"{ns}/cmd_vel", f"{ns}/robot_description"} <= names
        assert "/joint_states" not in names and "/cmd_vel" not in names
        assert "/clock" in names  # the one global topic a sim publishes
        # drive only bow1: forward, and its left shoulder
        u = np.zeros(bow.N_ARM_JOINTS)
        u[0] = 0.5
        x0 = {ns: s.world.base.x for ns, s in sims.items()}
        q0 = {ns: s.world.q.copy() for ns, s in sims.items()}
        for _ in range(20):
            cmd = TwistStamped()
            cmd.twist.linear.x = 0.3
            drivers["/bow1"].cmd_vel.publish(cmd)
            drivers["/bow1"].arm.publish(ros_io.msg_class(bow.ARM_VELOCITY_COMMAND)(data=[float(x) for x in u]))
            spin_until(ex, lambda: False, 0.02)
        assert sims["/bow1"].world.base.x > x0["/bow1"] + 0.05 and sims["/bow1"].world.q[0] > q0["/bow1"][0] + 0.05
        assert sims["/bow2"].world.base.x == x0["/bow2"]
        np.testing.assert_array_equal(sims["/bow2"].world.q, q0["/bow2"])
        assert sims["/bow2"].counts["base_accepted"] == 0 and sims["/bow2"].counts["arm_accepted"] == 0
        # and each driver hears its own robot: bow2's odometry never moved
        assert all(o.pose.pose.position.x == x0["/bow2"] for o in drivers["/bow2"].odom)
        assert drivers["/bow1"].odom[-1].pose.pose.position.x > x0["/bow1"] + 0.05
    finally:
        for n in nodes:
            ex.remove_node(n)
            n.destroy_node()
        ex.shutdown()
