"""The co-transport scene: the robot, the sheet between its grippers and the person's hands, the person
walking a path, and the path's obstacles, all in one pybullet client.

At start the sheet lies flat at its rest shape from the robot's gripper tips (its robot edge) towards
the way the base faces; the person stands facing the robot with their gloves on the far corners, hands
at the grippers' height and the held edge's length apart (so the sheet starts unstrained; the controllers
then bring it to the optimal pose). The person waits ``start_delay`` seconds (the sheet settles),
then walks the path. Every robot step the person and the four carriers move; the sheet
(:class:`~bow_sim_bridge.sheet_solver.SheetSolver`, the authors' settings by default) steps at its own time step,
a whole number of robot steps, and its grasp patches follow the carriers.

Without ``drawn`` the world holds no pybullet soft body. With it (a render copy, or a camera rendered on the
physics thread) a pybullet mesh of the sheet, every node anchored, is kept for drawing only:
:meth:`CoTransportScene.draw` places its nodes where the solver put them, and its sync step moves nothing.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet

from bow_cloth_control.interface import LINK_LEFT_GRIPPER, LINK_RIGHT_GRIPPER
from bow_sim_bridge.cloth import BulletCloth, ClothMesh, ClothSpec
from bow_sim_bridge.person import TORSO_RADIUS, Hands, PersonPath, hand_positions
from bow_sim_bridge.sheet_solver import SheetDiverged, SheetSolver
from bow_sim_bridge.unicycle import Pose2D
from bow_sim_bridge.world import BowWorld

SHEET_RGBA = (0.95, 0.85, 0.55, 1.0)
BODY_RGBA = (0.45, 0.45, 0.5, 1.0)
OBSTACLE_RGBA = (0.2, 0.65, 0.25, 1.0)


@dataclass(frozen=True)
class SceneSpec:
    cloth: ClothSpec = ClothSpec()
    path: PersonPath | None = None
    start_delay: float = 2.0  # [s] before the person starts walking
    glove_left_rgba: tuple = (0.1, 0.75, 0.2, 1.0)  # green
    glove_right_rgba: tuple = (0.7, 0.1, 0.8, 1.0)  # purple
    glove_radius: float = 0.045  # [m]
    hand_forward: float = 0.35  # [m] hands in front of the person's body centre


def yaw_transform(p: np.ndarray, yaw: float) -> np.ndarray:
    """Homogeneous transform (4, 4): rotation ``yaw`` about z, translation ``p`` (3,)."""
    c, s = math.cos(yaw), math.sin(yaw)
    T = np.eye(4)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:3, 3] = p
    return T


class PersonBody:
    """The person's visual bodies (no collision): torso, head and two coloured gloves."""

    def __init__(self, client, spec: SceneSpec):
        self.client = client
        def visual(**kw):
            return client.createVisualShape(**kw)
        self.torso = client.createMultiBody(0, -1, visual(shapeType=pybullet.GEOM_CYLINDER, radius=TORSO_RADIUS,
                                                          length=1.0, rgbaColor=BODY_RGBA))
        self.head = client.createMultiBody(0, -1, visual(shapeType=pybullet.GEOM_SPHERE, radius=0.11,
                                                         rgbaColor=(0.85, 0.7, 0.6, 1.0)))
        self.gloves = [client.createMultiBody(0, -1, visual(shapeType=pybullet.GEOM_SPHERE, radius=spec.glove_radius,
                                                            rgbaColor=rgba))
                       for rgba in (spec.glove_left_rgba, spec.glove_right_rgba)]

    def place(self, body: Pose2D, left: np.ndarray, right: np.ndarray) -> None:
        c = self.client
        q = c.getQuaternionFromEuler([0.0, 0.0, body.theta])
        c.resetBasePositionAndOrientation(self.torso, [body.x, body.y, 0.95], q)
        c.resetBasePositionAndOrientation(self.head, [body.x, body.y, 1.6], q)
        for glove, p in zip(self.gloves, (left, right)):
            c.resetBasePositionAndOrientation(glove, p.tolist(), q)


def add_obstacles(client, path: PersonPath | None, T_world_start: np.ndarray) -> list[int]:
    """The path's boxes as static bodies, placed in the person's start frame ``T_world_start``."""
    ids = []
    for o in (path.obstacles if path else ()):
        half = [s / 2.0 for s in o.size]
        p = T_world_start @ np.array([o.center[0], o.center[1], 0.0, 1.0])
        yaw = math.atan2(T_world_start[1, 0], T_world_start[0, 0])
        ids.append(client.createMultiBody(
            0, client.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half),
            client.createVisualShape(pybullet.GEOM_BOX, halfExtents=half, rgbaColor=OBSTACLE_RGBA),
            basePosition=[p[0], p[1], half[2]], baseOrientation=client.getQuaternionFromEuler([0, 0, yaw])))
    return ids


@dataclass(frozen=True)
class Layout:
    """Where things start: the sheet's rest pose, the person's start pose and hands."""

    T_world_sheet: np.ndarray
    person_start: Pose2D
    hands: Hands


def initial_layout(world: BowWorld, spec: SceneSpec) -> Layout:
    p_left, _ = world.link_pose(LINK_LEFT_GRIPPER)
    p_right, _ = world.link_pose(LINK_RIGHT_GRIPPER)
    heading = world.base.theta
    origin = (p_left + p_right) / 2.0
    T_world_sheet = yaw_transform(origin, heading)
    span = spec.cloth.span
    hands_mid = T_world_sheet @ np.array([span, 0.0, 0.0, 1.0])
    person = Pose2D(hands_mid[0] + spec.hand_forward * math.cos(heading),
                    hands_mid[1] + spec.hand_forward * math.sin(heading),
                    math.atan2(math.sin(heading + math.pi), math.cos(heading + math.pi)))
    return Layout(T_world_sheet, person, Hands(spec.hand_forward, float(origin[2]), spec.cloth.edge_held))


DRAW_SYNC_STEP = 1e-9  # [s] the drawn mesh's only physics step, after its nodes are placed (see draw())


class CoTransportScene:
    """Sheet, person and obstacles added to a :class:`BowWorld`; steps with it.

    ``sheet_failure`` is None while the sheet steps normally; once it diverges (a non-finite state or a link
    past ``max_stretch_abort`` times its rest length) it says why, and the sheet is no longer stepped."""

    def __init__(self, world: BowWorld, spec: SceneSpec, drawn: bool = False):
        self.world, self.spec = world, spec
        self.layout = initial_layout(world, spec)
        self.mesh = ClothMesh.build(spec.cloth)
        ratio = spec.cloth.solver.time_step / world.dt
        if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
            raise ValueError(f"the sheet's time step {spec.cloth.solver.time_step:g} s is not a whole number of "
                             f"robot steps ({world.dt:g} s)")
        self.steps_per_sheet_step = int(round(ratio))
        self.sheet = SheetSolver(self.mesh, None, self.layout.T_world_sheet)
        self.sheet_failure: str | None = None
        self._robot_steps = 0
        self.drawing = None
        if drawn:
            self.drawing = BulletCloth(world.client, self.mesh, self.layout.T_world_sheet, kinematic=True)
            world.client.changeVisualShape(self.drawing.body, -1, rgbaColor=SHEET_RGBA)
        self.person_body = PersonBody(world.client, spec)
        self.obstacles = add_obstacles(world.client, spec.path, self._start_frame())
        self.person = self.layout.person_start
        self.hands = hand_positions(self.person, self.layout.hands)  # (left, right) world [m]
        self.phase = "wait"
        self.person_body.place(self.person, *self.hands)
        for corner, T in self._carriers().items():
            self.sheet.attach(corner, T)
        world.after_step.append(self.after_robot_step)

    def _start_frame(self) -> np.ndarray:
        s = self.layout.person_start
        return yaw_transform(np.array([s.x, s.y, 0.0]), s.theta)

    def _carriers(self) -> dict:
        w = self.world
        def T_hand(p):
            return yaw_transform(p, self.person.theta)
        return {"robot_left": w.link_transform(LINK_LEFT_GRIPPER), "robot_right": w.link_transform(LINK_RIGHT_GRIPPER),
                "human_left": T_hand(self.hands[0]), "human_right": T_hand(self.hands[1])}

    def path_time(self, t: float) -> float:
        return t - self.spec.start_delay

    def after_robot_step(self, t: float) -> None:
        """Move the person and the carriers to sim time ``t``; step the sheet when its time step is due."""
        path = self.spec.path
        tp = self.path_time(t)
        if path is not None and tp > 0.0:
            self.person = path.pose_at(tp, self.layout.person_start)
            self.phase = path.twist_at(tp)[3]
        self.hands = hand_positions(self.person, self.layout.hands)
        self.person_body.place(self.person, *self.hands)
        for corner, T in self._carriers().items():
            self.sheet.move(corner, T)
        self._robot_steps += 1
        if self._robot_steps % self.steps_per_sheet_step == 0 and self.sheet_failure is None:
            try:
                self.sheet.step()
            except SheetDiverged as err:
                self.sheet_failure = str(err)

    def strain(self, positions: np.ndarray | None = None):
        """Eq. 3 over the sheet's whole link set (structural, diagonal and bending: the paper's 2-neighbourhood)."""
        return self.sheet.strain_all_links(positions)

    def draw(self, positions: np.ndarray | None = None) -> None:
        """Place the drawn mesh's nodes (``positions`` (N, 3), or the sheet's now) for the next render."""
        self.drawing.set_positions(self.sheet.positions() if positions is None else positions)
        # pybullet draws a soft body from the mesh it syncs in stepSimulation, not from resetMeshData's nodes; with
        # every node anchored and a step this short, the step moves nothing, and nothing else in the world is dynamic
        c = self.world.client
        c.setTimeStep(DRAW_SYNC_STEP)
        c.stepSimulation()

    def grasp_error(self, positions: np.ndarray | None = None) -> float:
        """Largest distance [m] of a grasped node from where its carrier holds it."""
        p = self.sheet.positions() if positions is None else positions
        return max(float(np.max(np.linalg.norm(p[nodes] - target, axis=1)))
                   for nodes, target in self.sheet.grasp_targets().values())
