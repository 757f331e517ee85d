"""The co-transport scene: the person walks the path, the sheet stays held by both parties, and the
fake BOW publishes the sheet, the ground truth and camera frames in which the gloves are where they are."""
import math

import numpy as np
import pytest
import scipy.sparse as sp
from conftest import spin_until
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node
from rclpy.parameter import Parameter

from bow_cloth_control import interface as bow
from bow_cloth_control import ros_io
from bow_cloth_control.executor import LeanExecutor
from bow_cloth_control.resources import urdf_path
from bow_sim_bridge.cloth import ClothSpec, SheetSettings
from bow_sim_bridge.fake_bow_node import CARRY_ARMS, FakeBow
from bow_sim_bridge.person import PATHS, hand_positions
from bow_sim_bridge.scene import CoTransportScene, SceneSpec
from bow_sim_bridge.world import BowWorld, new_client


def _scene(path="backwards_turn", delay=0.5, sheet_rate=120.0):
    world = BowWorld(new_client(), urdf_path(), 1 / 240, np.array(CARRY_ARMS))
    cloth = ClothSpec(solver=SheetSettings(time_step=1.0 / sheet_rate))
    return world, CoTransportScene(world, SceneSpec(cloth=cloth, path=PATHS[path], start_delay=delay))


def test_start_layout_holds_the_sheet_flat_between_grippers_and_gloves():
    world, scene = _scene()
    p = scene.sheet.positions()
    assert scene.strain(p).V == pytest.approx(0.0, abs=1e-9)
    left, right = scene.hands
    assert np.linalg.norm(left - right) == pytest.approx(0.4, abs=1e-6)
    g_left, _ = world.link_pose(bow.LINK_LEFT_GRIPPER)
    assert np.linalg.norm(left - g_left) == pytest.approx(math.hypot(0.6, 0.4), abs=1e-4)  # across the sheet
    assert p[scene.mesh.corners["human_left"]] == pytest.approx(left, abs=1e-6)
    assert p[scene.mesh.corners["robot_left"]] == pytest.approx(g_left, abs=1e-4)  # the carry pose is 0.4 m to 0.1 mm


@pytest.mark.parametrize("sheet_rate", [240.0, 120.0], ids=["sheet 240 Hz", "sheet 120 Hz"])
def test_person_walks_the_path_and_the_sheet_follows_when_the_robot_does(sheet_rate):
    """The robot drives exactly as the person backs up (the first 4 s of backwards_turn): the sheet stays near
    the strain it settled to at rest, and every grasped node stays with its gripper or glove."""
    world, scene = _scene(delay=1.0, sheet_rate=sheet_rate)
    every = int(round(240 / sheet_rate))
    start = scene.layout.person_start
    worst, settled, walking = 0.0, None, []
    for k in range(int(5.0 * 240)):
        moving = world.time >= scene.spec.start_delay
        if moving and settled is None:
            settled = scene.strain().V  # the sheet hanging at rest, before anyone moves
        world.step(np.zeros(14), 0.25 if moving else 0.0, 0.0)
        if k % every == every - 1:
            p = scene.sheet.positions()
            worst = max(worst, scene.grasp_error(p))
            if moving and k % 24 == 23:
                walking.append(scene.strain(p).V)
    t_path = world.time - scene.spec.start_delay
    expected = PATHS["backwards_turn"].pose_at(t_path, start)
    assert (scene.person.x, scene.person.y, scene.person.theta) == pytest.approx(
        (expected.x, expected.y, expected.theta), abs=1e-9)
    assert np.allclose(scene.hands, hand_positions(expected, scene.layout.hands))
    assert worst < 5e-3
    # kDP damps absolute velocity (Bullet's model): carried at 0.25 m/s the sheet trails a little, ~15 % more V
    assert settled > 0 and max(walking) < 1.3 * settled and abs(walking[-1] - settled) < 0.2 * settled, walking


def test_strain_grows_when_the_robot_does_not_follow():
    still_world, still = _scene(delay=1e6)  # nobody moves: the sheet hanging at rest
    world, scene = _scene(delay=0.0)  # the person backs up at once, the robot stays
    v = []
    for k in range(int(2.0 * 240)):
        world.step(np.zeros(14), 0.0, 0.0)
        still_world.step(np.zeros(14), 0.0, 0.0)
        if k % 120 == 119:
            v.append(scene.strain().V)
    assert v[-1] > 10 * still.strain().V and all(b > a for a, b in zip(v, v[1:]))


def _green(rgb):
    r, g, b = (rgb[..., i].astype(int) for i in range(3))
    return (g > 120) & (g > r + 60) & (g > b + 60)


def _purple(rgb):
    r, g, b = (rgb[..., i].astype(int) for i in range(3))
    return (r > 90) & (b > 110) & (g < 60)


def _authors_links(n: int) -> np.ndarray:
    """The links (L, 2) of the authors' n x n sheet, node (ix, iy) at index iy * n + ix: Bullet's CreatePatch with
    diagonals (x and y neighbours, one diagonal per quad alternating with the parity of ix + iy), then
    generateBendingConstraints(2): every pair of nodes two links apart (``reference/authors_code_facts.md``)."""
    idx = np.arange(n * n).reshape(n, n)  # [iy, ix]
    odd = (np.add.outer(np.arange(n - 1), np.arange(n - 1)) & 1).astype(bool)
    structural = np.concatenate([
        np.stack([idx[:, :-1].ravel(), idx[:, 1:].ravel()], 1),
        np.stack([idx[:-1, :].ravel(), idx[1:, :].ravel()], 1),
        np.stack([idx[:-1, :-1][odd], idx[1:, 1:][odd]], 1),
        np.stack([idx[:-1, 1:][~odd], idx[1:, :-1][~odd]], 1)])
    A = sp.coo_matrix((np.ones(len(structural)), structural.T), shape=(n * n, n * n)).tocsr()
    A = ((A + A.T) > 0).astype(int)
    two = ((A @ A) > 0).astype(int) - A.multiply(A) - sp.identity(n * n, dtype=int)
    bend = np.stack(sp.triu(two > 0, k=1).nonzero(), 1)
    assert len(structural) == 2760  # the authors' 31 x 31 sheet, as the reference counts it
    return np.concatenate([structural, bend])


def _eq3(points: np.ndarray) -> tuple[float, np.ndarray, tuple[float, float]]:
    """Eq. 3 for the sheet's nodes (N, 3) [m] in mesh order, against the flat grid's lengths: each link counted
    in both nodes' sums. Returns (V [m^2], each node's share (N,) [m^2], (largest, smallest) stretch ratio)."""
    spec = ClothSpec()
    n = int(round(math.sqrt(len(points))))
    X, Y = np.meshgrid(np.linspace(0.0, spec.span, n), np.linspace(-spec.edge_held / 2, spec.edge_held / 2, n))
    flat = np.stack([X.ravel(), Y.ravel()], 1)
    links = _authors_links(n)
    rest = np.linalg.norm(flat[links[:, 0]] - flat[links[:, 1]], axis=1)
    length = np.linalg.norm(points[links[:, 0]] - points[links[:, 1]], axis=1)
    e2 = (length - rest) ** 2
    cost = np.bincount(links[:, 0], e2, len(points)) + np.bincount(links[:, 1], e2, len(points))
    return float(cost.sum()), cost, (float(np.max(length / rest)), float(np.min(length / rest)))


class Recorder(Node):
    def __init__(self, context):
        super().__init__("recorder", context=context)
        self.msgs = {t.name: [] for t in (bow.CLOTH_STRAIN, bow.CLOTH_POINTS, bow.CLOTH_MARKERS, bow.GT_HANDS,
                                          bow.GT_PERSON_POSE, bow.COLOR_IMAGE)}
        for t in (bow.CLOTH_STRAIN, bow.CLOTH_POINTS, bow.CLOTH_MARKERS, bow.GT_HANDS, bow.GT_PERSON_POSE,
                  bow.COLOR_IMAGE):
            self.create_subscription(ros_io.msg_class(t), t.name, self.msgs[t.name].append, ros_io.qos(t))


@pytest.mark.slow  # pybullet or whole nodes: the quick set stays under 2 minutes
@pytest.mark.parametrize("camera_process", [True, False], ids=["render process", "render in thread"])
def test_fake_bow_publishes_the_sheet_and_ground_truth(ros_context, camera_process):
    sim = FakeBow(context=ros_context, parameter_overrides=[
        Parameter("real_time_factor", value=0.0), Parameter("person_path", value="backwards_turn"),
        Parameter("person_start_delay", value=0.5), Parameter("camera_process", value=camera_process),
        Parameter("markers_rate", value=5.0)])
    rec = Recorder(ros_context)
    ex = LeanExecutor(context=ros_context)
    ex.add_node(sim)
    ex.add_node(rec)
    try:
        assert spin_until(ex, lambda: sim.sim_time > 1.5 and len(rec.msgs[bow.COLOR_IMAGE.name]) >= 3
                          and rec.msgs[bow.CLOTH_MARKERS.name], 60.0)
        sim.stop()
        spin_until(ex, lambda: False, 0.2)
        cloud_msg = rec.msgs[bow.CLOTH_POINTS.name][-1]
        cloud = ros_io.point_cloud_from_msg(cloud_msg)
        assert len(cloud["x"]) == 961 and np.all(np.isfinite(cloud["z"]))
        # the published strain is eq. 3 of the published cloud, recomputed here from the authors' mesh as described
        (strain,) = [m for m in rec.msgs[bow.CLOTH_STRAIN.name] if m.header.stamp == cloud_msg.header.stamp]
        V, cost, stretch = _eq3(np.stack([cloud["x"], cloud["y"], cloud["z"]], axis=1).astype(float))
        assert strain.vector.x > 1e-3 and strain.vector.x == pytest.approx(V, rel=1e-4)
        np.testing.assert_allclose(cloud["cost"], cost, rtol=1e-3, atol=1e-9)
        assert (strain.vector.y, strain.vector.z) == pytest.approx(stretch, rel=1e-5)
        assert cloud_msg.header.frame_id == strain.header.frame_id == bow.FRAME_ODOM
        assert len(rec.msgs[bow.CLOTH_MARKERS.name][-1].markers[0].points) > 0
        # the ground truth is the scene's, stamped in sim time
        hands = rec.msgs[bow.GT_HANDS.name][-1]
        stamp = ros_io.time_from_msg(hands.header.stamp)
        assert 0 < stamp <= sim.sim_time + 1e-9 and hands.header.frame_id == bow.FRAME_ODOM and len(hands.poses) == 2
        # the gloves are seen where the ground truth puts them, in a frame rendered at the same sim time
        by_stamp = {ros_io.time_from_msg(m.header.stamp): m for m in rec.msgs[bow.GT_HANDS.name]}
        image = rec.msgs[bow.COLOR_IMAGE.name][-1]
        t_img = ros_io.time_from_msg(image.header.stamp)
        assert t_img in by_stamp, "camera frames and ground truth share stamps"
        rgb = ros_io.image_from_msg(image)
        p_cam, R_cam = sim.world.link_pose(bow.FRAME_CAMERA_OPTICAL)  # the robot has not moved
        for pose, mask in zip(by_stamp[t_img].poses, (_green(rgb), _purple(rgb))):
            expected = sim.camera.project(R_cam.T @ (ros_io.position_from_msg(pose) - p_cam))[0]
            v, u = np.nonzero(mask)
            assert u.size > 10, "glove not visible"
            assert np.hypot(u.mean() - expected[0], v.mean() - expected[1]) < 3.0
    finally:
        ex.remove_node(rec)
        ex.remove_node(sim)
        rec.destroy_node()
        sim.destroy_node()
        ex.shutdown()


def test_a_diverged_sheet_is_reported_and_never_published(ros_context):
    """A sheet state that turns non-finite (here: one node set to NaN) stops the sheet's publishing at once, and
    /diagnostics says ERROR with the reason; the robot's own state goes on."""
    sim = FakeBow(context=ros_context, parameter_overrides=[
        Parameter("real_time_factor", value=0.0), Parameter("camera_rate", value=0.0),
        Parameter("diagnostics_period", value=0.1)])
    node = Node("listener", context=ros_context)
    strain, diag, joints = [], [], []
    node.create_subscription(ros_io.msg_class(bow.CLOTH_STRAIN), bow.CLOTH_STRAIN.name, strain.append,
                             ros_io.qos(bow.CLOTH_STRAIN))
    node.create_subscription(ros_io.msg_class(bow.DIAGNOSTICS), bow.DIAGNOSTICS.name, diag.append,
                             ros_io.qos(bow.DIAGNOSTICS))
    node.create_subscription(ros_io.msg_class(bow.JOINT_STATES), bow.JOINT_STATES.name, joints.append,
                             ros_io.qos(bow.JOINT_STATES))
    ex = LeanExecutor(context=ros_context)
    ex.add_node(sim)
    ex.add_node(node)
    try:
        assert spin_until(ex, lambda: len(strain) > 5, 30.0)
        sheet, step = sim.scene.sheet, sim.scene.sheet.step

        def diverging_step():  # on the physics thread, inside a step, as a diverging step leaves it (set from
            # this thread, the NaN could be published by a strain between two sheet steps before any step saw it)
            sheet._state[0][480] = np.nan
            return step()

        sheet.step = diverging_step
        assert spin_until(ex, lambda: sim.scene.sheet_failure is not None, 10.0)
        t_fail = sim.sim_time

        def errors():
            return [s for m in diag for s in m.status if s.name.endswith("fake BOW") and "diverged" in s.message]

        assert spin_until(ex, lambda: errors() and sim.sim_time > t_fail + 0.5, 30.0)
        status = errors()[-1]
        assert status.level == DiagnosticStatus.ERROR and "non-finite" in status.message
        assert {kv.key: kv.value for kv in status.values}["sheet"] == "diverged"
        late = [m for m in strain if ros_io.time_from_msg(m.header.stamp) > t_fail]
        assert not late and all(np.isfinite(m.vector.x) for m in strain)
        # the robot's state goes on (awaited: free-running, the sim publishes faster than this executor takes it)
        assert spin_until(ex, lambda: ros_io.time_from_msg(joints[-1].header.stamp) > t_fail + 0.4, 10.0)
    finally:
        ex.remove_node(node)
        ex.remove_node(sim)
        node.destroy_node()
        sim.destroy_node()
        ex.shutdown()
