"""The fake BOW's robot in pybullet: what a step writes is what pybullet then holds, joint by joint."""
import math

import numpy as np
import pytest

from bow_cloth_control.resources import urdf_path
from bow_sim_bridge.world import ARM_JOINTS, HEAD_JOINT, BowWorld, Pose2D, new_client

NEUTRAL = [0.0, -0.55, 0.0, 0.75, 0.0, 1.26, 0.0] * 2


def _joint_index(world: BowWorld) -> dict:
    c = world.client
    return {c.getJointInfo(world.robot, j)[1].decode(): j for j in range(c.getNumJoints(world.robot))}


@pytest.mark.parametrize("steps", [1, 30])
def test_a_step_leaves_pybullet_holding_the_world_s_state(steps):
    """Each arm joint's position and velocity, the head's pan and the base's pose, read back from pybullet one
    joint at a time by name, are the world's after stepping with a different speed for every joint."""
    world = BowWorld(new_client(), urdf_path(), 1 / 240, np.array(NEUTRAL), Pose2D(0.3, -0.2, 0.4))
    u = np.linspace(-0.4, 0.5, len(ARM_JOINTS))  # [rad/s]
    for _ in range(steps):
        world.step(u, 0.2, -0.3, head_target=0.5)
    c, index = world.client, _joint_index(world)
    for i, name in enumerate(ARM_JOINTS):
        q, qd = c.getJointState(world.robot, index[name])[:2]
        assert (q, qd) == pytest.approx((world.q[i], world.qd[i]), abs=1e-12), name
    assert world.qd == pytest.approx(u, abs=1e-9)  # no joint near its limit: every speed as commanded
    assert c.getJointState(world.robot, index[HEAD_JOINT])[0] == pytest.approx(world.head_pan, abs=1e-12)
    assert world.head_pan == pytest.approx(min(0.5, steps / 240), abs=1e-9)  # at most 1 rad/s
    (x, y, z), quat = c.getBasePositionAndOrientation(world.robot)
    yaw = c.getEulerFromQuaternion(quat)[2]
    assert (x, y, z) == pytest.approx((world.base.x, world.base.y, 0.0), abs=1e-7)
    assert math.remainder(yaw - world.base.theta, 2 * math.pi) == pytest.approx(0.0, abs=1e-6)
    assert world.base.theta == pytest.approx(0.4 - 0.3 * steps / 240, abs=1e-9)
