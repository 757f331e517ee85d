"""The Baxter-On-Wheels in a pybullet world: kinematic joints, a unicycle base and a head camera.

The robot is moved kinematically, as a velocity-controlled robot with ideal low-level tracking: each
physics step integrates the commanded joint velocities (clamped to the URDF's velocity limits, then the
positions to its position limits) and the base command with the exact unicycle model (eq. 2), writes the
result into pybullet, then runs the ``after_step`` hooks (the scene: the person and the sheet). pybullet
itself never steps this world: nothing in it is dynamic. No rclpy here; the fake BOW node drives this class.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet
from pybullet_utils.bullet_client import BulletClient

from bow_cloth_control.interface import ARM_JOINTS, FRAME_CAMERA_OPTICAL, HEAD_JOINT
from bow_sim_bridge.camera import PinholeCamera, view_matrix_gl
from bow_sim_bridge.floor import CheckerFloor
from bow_sim_bridge.unicycle import Pose2D, integrate


class WorldError(RuntimeError):
    """The world cannot be built from what it was given (URDF, sizes)."""


@dataclass(frozen=True)
class JointLimits:
    """Position [rad] and velocity [rad/s] limits (n,) in ARM_JOINTS order, read from the URDF."""

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray


@dataclass(frozen=True)
class BaseLimits:
    """Limits of the wheelchair: |v| [m/s], |omega| [rad/s]. No public spec; see docs/interfaces.md."""

    linear: float = 1.0
    angular: float = 1.0


def new_client() -> BulletClient:
    """A headless pybullet physics server (DIRECT mode) of its own."""
    return BulletClient(connection_mode=pybullet.DIRECT)


class BowWorld:
    """The robot on a floor, stepped at a fixed ``dt``."""

    def __init__(self, client: BulletClient, urdf_path: Path, dt: float, arm_q0: np.ndarray,
                 base_pose: Pose2D = Pose2D(), head_pan: float = 0.0, base_limits: BaseLimits = BaseLimits()):
        """``dt`` [s] is the robot's integration step. Nothing in the world is dynamic (the robot's joints and base
        are written, the sheet is stepped by its own solver), so pybullet never steps it: it only answers link
        poses and renders."""
        self.client = client
        self.dt = float(dt)
        self.base_limits = base_limits
        self._steps = 0
        client.resetSimulation()
        client.setGravity(0.0, 0.0, -9.81)
        # drawn into each frame by ray casting, not by pybullet: nothing touches it, and TinyRenderer spent a third
        # of a frame on a textured plane (None: no floor in the images)
        self.floor: CheckerFloor | None = CheckerFloor()
        try:
            self.robot = client.loadURDF(str(urdf_path), useFixedBase=True)
        except pybullet.error as err:
            raise WorldError(f"pybullet cannot load {urdf_path}: {err}") from None
        self.urdf_path = Path(urdf_path)
        joints = {}
        self._links = {}
        for j in range(client.getNumJoints(self.robot)):
            info = client.getJointInfo(self.robot, j)
            joints[info[1].decode()] = (j, info)
            self._links[info[12].decode()] = j
        missing = [n for n in ARM_JOINTS + (HEAD_JOINT,) if n not in joints]
        if missing:
            raise WorldError(f"{urdf_path} lacks joints {missing}")
        self._arm_idx = [joints[n][0] for n in ARM_JOINTS]
        self._head_idx = joints[HEAD_JOINT][0]
        self._joint_idx = [*self._arm_idx, self._head_idx]  # the order _write_state writes them in
        self.limits = JointLimits(
            lower=np.array([joints[n][1][8] for n in ARM_JOINTS]),
            upper=np.array([joints[n][1][9] for n in ARM_JOINTS]),
            velocity=np.array([joints[n][1][11] for n in ARM_JOINTS]),
        )
        head_info = joints[HEAD_JOINT][1]
        self.head_limits = (head_info[8], head_info[9])
        # joints are written every step; switch off pybullet's default velocity motors
        client.setJointMotorControlArray(self.robot, self._arm_idx + [self._head_idx], pybullet.VELOCITY_CONTROL,
                                         forces=[0.0] * (len(self._arm_idx) + 1))
        arm_q0 = np.asarray(arm_q0, dtype=float)
        if arm_q0.shape != (len(ARM_JOINTS),):
            raise WorldError(f"arm_q0 must hold {len(ARM_JOINTS)} values, got {arm_q0.size}")
        if np.any(arm_q0 < self.limits.lower) or np.any(arm_q0 > self.limits.upper):
            bad = [n for n, q, lo, hi in zip(ARM_JOINTS, arm_q0, self.limits.lower, self.limits.upper)
                   if not lo <= q <= hi]
            raise WorldError(f"initial arm positions outside the URDF limits for {bad}")
        if not self.head_limits[0] <= head_pan <= self.head_limits[1]:
            raise WorldError(f"head_pan {head_pan} outside [{self.head_limits[0]}, {self.head_limits[1]}]")
        self.q = arm_q0.copy()  # (14,) [rad]
        self.qd = np.zeros(len(ARM_JOINTS))  # (14,) [rad/s], as achieved in the last step
        self.head_pan = float(head_pan)
        self.head_qd = 0.0  # [rad/s]
        self.head_speed = 1.0  # [rad/s] of the head pan (the SDK commands a speed ratio; ~1 rad/s observed)
        self.base = base_pose
        self.base_twist = (0.0, 0.0)  # (v [m/s], omega [rad/s]) achieved in the last step
        self.time = 0.0  # sim time [s]
        self.after_step = []  # callables of the sim time, run after each step moved the robot (the scene)
        self._write_state()

    # --- stepping ---------------------------------------------------------------------------------
    def step(self, u_arm: np.ndarray, v: float, omega: float, head_target: float | None = None) -> None:
        """Advance one ``dt`` with arm joint velocities ``u_arm`` (14,) [rad/s] and base (v, omega); the head
        pans towards ``head_target`` [rad] (None: holds) at most ``head_speed``."""
        if head_target is not None:
            target = float(np.clip(head_target, *self.head_limits))
            step = self.head_speed * self.dt
            delta = float(np.clip(target - self.head_pan, -step, step))
            self.head_pan += delta
            self.head_qd = delta / self.dt
        else:
            self.head_qd = 0.0
        u = np.clip(u_arm, -self.limits.velocity, self.limits.velocity)
        q_new = np.clip(self.q + u * self.dt, self.limits.lower, self.limits.upper)
        self.qd = (q_new - self.q) / self.dt
        self.q = q_new
        v = float(np.clip(v, -self.base_limits.linear, self.base_limits.linear))
        omega = float(np.clip(omega, -self.base_limits.angular, self.base_limits.angular))
        self.base = integrate(self.base, v, omega, self.dt)
        self.base_twist = (v, omega)
        self._steps += 1
        self.time = self._steps * self.dt  # no drift from adding dt up
        self._write_state()
        for hook in self.after_step:
            hook(self.time)

    def set_state(self, q: np.ndarray, base: Pose2D, head_pan: float) -> None:
        """Place the robot without stepping (a render copy of the world)."""
        self.q, self.base, self.head_pan = np.asarray(q, dtype=float), base, float(head_pan)
        self._write_state()

    def _write_state(self) -> None:
        c = self.client
        c.resetBasePositionAndOrientation(self.robot, [self.base.x, self.base.y, 0.0],
                                          c.getQuaternionFromEuler([0.0, 0.0, self.base.theta]))
        # one call for the 15 joints: 31 us a step against 140 us joint by joint, on the physics thread at 240 Hz
        c.resetJointStatesMultiDof(self.robot, self._joint_idx, [[q] for q in self.q.tolist()] + [[self.head_pan]],
                                   [[qd] for qd in self.qd.tolist()] + [[0.0]])

    # --- queries ----------------------------------------------------------------------------------
    def link_transform(self, link: str) -> np.ndarray:
        """Homogeneous transform (4, 4) of a URDF link frame in the world."""
        p, R = self.link_pose(link)
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, p
        return T

    def link_pose(self, link: str) -> tuple[np.ndarray, np.ndarray]:
        """Position (3,) [m] and rotation (3, 3) of a URDF link frame in the world (= odom)."""
        state = self.client.getLinkState(self.robot, self._links[link], computeForwardKinematics=True)
        return np.array(state[4]), np.array(self.client.getMatrixFromQuaternion(state[5])).reshape(3, 3)

    def render(self, camera: PinholeCamera) -> tuple[np.ndarray, np.ndarray]:
        """RGB (H, W, 3) uint8 and metric depth (H, W) float32 from the head camera (TinyRenderer, then the floor)."""
        p, R = self.link_pose(FRAME_CAMERA_OPTICAL)
        _, _, rgba, zbuf, _ = self.client.getCameraImage(
            camera.width, camera.height, viewMatrix=view_matrix_gl(p, R),
            projectionMatrix=camera.projection_matrix_gl(), renderer=pybullet.ER_TINY_RENDERER,
            flags=pybullet.ER_NO_SEGMENTATION_MASK)
        rgb = np.ascontiguousarray(np.asarray(rgba, dtype=np.uint8).reshape(camera.height, camera.width, 4)[:, :, :3])
        depth = camera.depth_from_zbuffer(np.asarray(zbuf).reshape(camera.height, camera.width))
        if self.floor is not None:
            self.floor.draw(camera, p, R, rgb, depth)
        return rgb, depth
