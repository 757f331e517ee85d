"""The sheet: V(p) of eq. 3, settling, and grasps that follow their carriers."""
import math

import numpy as np
import pytest

from bow_sim_bridge.cloth import BulletCloth, ClothMesh, ClothSpec, strain, transform
from bow_sim_bridge.world import new_client

MESH = ClothMesh.build()


def test_mesh_is_the_papers():
    assert MESH.n_nodes == 31 * 31
    # 2-neighbourhood: every interior node has its 8 surrounding nodes as neighbours
    degree = np.bincount(MESH.links.ravel(), minlength=MESH.n_nodes)
    interior = MESH.grid[1:-1, 1:-1].ravel()
    assert np.all(degree[interior] == 8) and degree[MESH.corners["robot_left"]] == 3
    assert len({tuple(sorted(l)) for l in MESH.links.tolist()}) == len(MESH.links)  # each link once
    span = MESH.rest[:, 0].max() - MESH.rest[:, 0].min()
    edge = MESH.rest[:, 1].max() - MESH.rest[:, 1].min()
    assert (span, edge) == pytest.approx((0.6, 0.4))  # default: each party holds a short (0.4 m) edge
    long = ClothMesh.build(ClothSpec(held_edge="long"))
    assert np.ptp(long.rest[:, 1]) == pytest.approx(0.6) and np.ptp(long.rest[:, 0]) == pytest.approx(0.4)


def test_corners_and_patches():
    r = MESH.rest
    assert r[MESH.corners["robot_left"]][:2] == pytest.approx([0.0, 0.2])
    assert r[MESH.corners["human_right"]][:2] == pytest.approx([0.6, 0.2])  # across from robot_left
    for corner, nodes in MESH.patches.items():
        d = np.linalg.norm(r - r[MESH.corners[corner]], axis=1)
        assert set(nodes) == set(np.flatnonzero(d <= 0.04 + 1e-9)) and len(nodes) >= 4


def _v_brute_force(mesh, p):
    """Eq. 3 literally: for each node, over its neighbours (each link seen from both ends)."""
    neighbours = {i: set() for i in range(mesh.n_nodes)}
    rest = {}
    for (a, b), l in zip(mesh.links.tolist(), mesh.rest_lengths):
        neighbours[a].add(b)
        neighbours[b].add(a)
        rest[(a, b)] = rest[(b, a)] = l
    return sum((np.linalg.norm(p[i] - p[j]) - rest[(i, j)]) ** 2 for i in neighbours for j in neighbours[i])


def test_strain_is_eq3():
    rng = np.random.default_rng(0)
    p = MESH.rest + rng.normal(scale=0.003, size=MESH.rest.shape)
    s = strain(MESH, p)
    assert s.V == pytest.approx(_v_brute_force(MESH, p), rel=1e-10)
    assert s.node_cost.sum() == pytest.approx(s.V, rel=1e-12) and np.all(s.node_cost >= 0)


def test_strain_zero_at_rest_and_grows_when_pulled_or_pushed():
    assert strain(MESH, MESH.rest).V == 0.0
    # rigid motions keep V = 0
    c, s = math.cos(0.7), math.sin(0.7)
    T = np.array([[c, -s, 0, 1.0], [s, c, 0, -2.0], [0, 0, 1, 0.8], [0, 0, 0, 1]])
    assert strain(MESH, transform(T, MESH.rest)).V == pytest.approx(0.0, abs=1e-24)
    values = [strain(MESH, MESH.rest * [k, 1, 1]).V for k in (0.8, 0.9, 1.0, 1.1, 1.2)]
    assert values[0] > values[1] > values[2] == 0.0 < values[3] < values[4]
    assert strain(MESH, MESH.rest * [1.1, 1, 1]).max_stretch == pytest.approx(1.1)


def _flat_cloth(client, z=1.0):
    T = np.eye(4)
    T[2, 3] = z
    cloth = BulletCloth(client, MESH, T)
    for corner in MESH.patches:
        cloth.attach(corner, np.eye(4))
    return cloth


@pytest.mark.slow  # pybullet or whole nodes: the quick set stays under 2 minutes
def test_hanging_sheet_settles_and_stays():
    client = new_client()
    client.setGravity(0, 0, -9.81)
    client.setTimeStep(1 / 240)
    cloth = _flat_cloth(client)
    for _ in range(3 * 240):  # 3 s
        cloth.before_step()
        client.stepSimulation()
    p0 = cloth.positions()
    v0 = strain(MESH, p0).V
    for _ in range(240):
        cloth.before_step()
        client.stepSimulation()
    p1 = cloth.positions()
    speed = np.max(np.linalg.norm(p1 - p0, axis=1))  # [m/s] over the last second
    assert speed < 1e-3, f"sheet still moving at {speed} m/s"
    assert strain(MESH, p1).V == pytest.approx(v0, rel=1e-3)
    sag = 1.0 - p1[:, 2].min()
    assert 0.01 < sag < 0.1, f"a sheet held at its four corners sags {sag} m"
    assert v0 > 0  # gravity: V = 0 is unattainable (fig. 4)


@pytest.mark.slow  # pybullet or whole nodes: the quick set stays under 2 minutes
def test_grasps_follow_their_carriers():
    """Carriers move at the paper's fastest speed (0.6 m/s) and turn at 11.25 deg/s: every grasped node
    stays within 5 mm of where its carrier holds it, at every probe."""
    client = new_client()
    client.setGravity(0, 0, -9.81)
    client.setTimeStep(1 / 240)
    cloth = _flat_cloth(client)
    worst = 0.0
    for k in range(2 * 240):
        t = (k + 1) / 240
        yaw = math.radians(11.25) * t
        c, s = math.cos(yaw), math.sin(yaw)
        T = np.array([[c, -s, 0, 0.6 * t], [s, c, 0, 0.1 * math.sin(3 * t)], [0, 0, 1, 0.05 * t], [0, 0, 0, 1]])
        for corner in MESH.patches:
            cloth.move(corner, T)
        cloth.before_step()
        client.stepSimulation()
        p = cloth.positions()
        for nodes, target in cloth.grasp_targets().values():
            worst = max(worst, float(np.max(np.linalg.norm(p[nodes] - target, axis=1))))
    assert worst < 5e-3


def _rss_mb() -> float:
    with open("/proc/self/status") as f:
        return next(int(line.split()[1]) / 1024.0 for line in f if line.startswith("VmRSS"))


def test_moving_the_nodes_does_not_leak_memory():
    """pybullet's resetMeshData keeps every sequence it is given; set_positions must not feed it new ones."""
    from bow_sim_bridge.cloth import BulletCloth, ClothMesh, ClothSpec
    from bow_sim_bridge.world import new_client

    client = new_client()
    cloth = BulletCloth(client, ClothMesh.build(ClothSpec()), np.eye(4))
    p0 = cloth.positions()
    cloth.set_positions(p0)
    before = _rss_mb()
    for k in range(1000):  # ~190 MB if every call leaked its argument
        cloth.set_positions(p0 + 1e-4 * k)
    np.testing.assert_allclose(cloth.positions(), p0 + 1e-4 * 999, atol=1e-6)
    assert _rss_mb() - before < 20.0
    client.disconnect()
