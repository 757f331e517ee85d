"""The compiled sheet solver (bow_sim_bridge/sheet_solver.py) against independent references: the link sets
against graph distances (scipy's shortest paths) and the mesh's triangles, the compiled step against a
line-by-line Python transcription of btSoftBody's, and the whole solver against pybullet's own legacy soft
body (BulletCloth) run on the same mesh with the same grasps. Run with -s to see the figures."""
import math

import numpy as np
import pytest
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import shortest_path
from scipy.spatial.transform import Rotation

from bow_sim_bridge.cloth import BulletCloth, ClothMesh, ClothSpec, strain, transform
from bow_sim_bridge.sheet_solver import SheetDiverged, SheetSettings, SheetSolver, build_links, create_patch
from bow_sim_bridge.world import new_client

MESH = ClothMesh.build()
Z = 1.0  # [m] height of the flat sheet: nothing below it in pybullet's world, far above our floor
T_SHEET = np.eye(4)
T_SHEET[2, 3] = Z
PAPER_V = 0.108  # [m^2] the paper's optimum


def _pose(p, R=np.eye(3)):
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p
    return T


def _rot(axis, deg):
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    R = np.eye(3)
    R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
    return R


def _carriers_at_corners(mesh=MESH, T=T_SHEET):
    """corner -> a carrier frame at the corner node of the flat sheet, axes along the world's."""
    return {c: _pose(transform(T, mesh.rest[[k]])[0]) for c, k in mesh.corners.items()}


def _grip(separation, robot_width=0.4, human_width=0.4, human_R=np.eye(3), robot_R=np.eye(3)):
    """Carriers level at height Z: the robot's grippers at x = 0, the hands at x = separation, each pair
    ``width`` apart along y (robot_left and human_right at y > 0, as the mesh's corners)."""
    y_r, y_h = robot_width / 2.0, human_width / 2.0
    return {"robot_left": _pose([0.0, y_r, Z], robot_R), "robot_right": _pose([0.0, -y_r, Z], robot_R),
            "human_right": _pose([separation, y_h, Z], human_R), "human_left": _pose([separation, -y_h, Z], human_R)}


def _between(A, B, t):
    """The pose a fraction t of the way from A to B (4, 4): position along the line, rotation about one axis."""
    turn = Rotation.from_matrix(B[:3, :3] @ A[:3, :3].T).as_rotvec()
    return _pose(A[:3, 3] + t * (B[:3, 3] - A[:3, 3]), Rotation.from_rotvec(t * turn).as_matrix() @ A[:3, :3])


def _drive(sheets, start, goal, steps, ramp):
    """Move every carrier from ``start`` to ``goal`` (corner -> (4, 4)) rigidly over ``ramp`` steps, then hold;
    ``sheets``: callables (corner -> T) -> None that move and step one sheet."""
    for k in range(steps):
        t = min(1.0, (k + 1) / ramp)
        poses = {c: _between(start[c], goal[c], t) if t < 1.0 else goal[c] for c in start}
        for step in sheets:
            step(poses)


def _solver_stepper(solver):
    def step(poses):
        for c, T in poses.items():
            solver.move(c, T)
        solver.step()
    return step


# -- link sets ------------------------------------------------------------------------------------------


def _structural_graph_distances(links, n):
    s = links.nodes[~links.bending]
    A = csr_matrix((np.ones(len(s)), (s[:, 0], s[:, 1])), shape=(n, n))
    return shortest_path(A, directed=False, unweighted=True)


@pytest.mark.parametrize("mesh_kind", ["authors", "both_diagonals"])
def test_bending_links_join_nodes_exactly_two_apart(mesh_kind):
    links = build_links(MESH, SheetSettings(mesh=mesh_kind))
    D = _structural_graph_distances(links, MESH.n_nodes)
    b = links.nodes[links.bending]
    assert np.all(D[b[:, 0], b[:, 1]] == 2)
    assert len({frozenset(p) for p in b.tolist()}) == len(b)  # each pair once
    assert len(b) == int(np.sum(np.triu(D == 2)))  # and every pair at distance 2 is one
    # generateBendingConstraints' order: for j, then i > j, the link (i, j)
    key = [(j, i) for i, j in b.tolist()]
    assert all(i > j for j, i in key) and key == sorted(key)
    print(f"\n{mesh_kind}: {np.sum(~links.bending)} structural+diagonal, {len(b)} bending links")


def test_authors_mesh_is_create_patch():
    links = build_links(MESH, SheetSettings())
    assert (np.sum(~links.bending), np.sum(links.bending), len(links)) == (2760, 7018, 9778)
    g = MESH.grid
    ny, nx = g.shape
    ij = {int(g[j, i]): (i, j) for j in range(ny) for i in range(nx)}
    diagonals = set()
    for a, b in links.nodes[~links.bending].tolist():
        (ia, ja), (ib, jb) = ij[a], ij[b]
        if abs(ia - ib) + abs(ja - jb) == 2:
            diagonals.add(frozenset((a, b)))
        else:
            assert abs(ia - ib) + abs(ja - jb) == 1
    assert len(diagonals) == (nx - 1) * (ny - 1)  # one per quad, alternating with the parity of i + j
    for j in range(ny - 1):
        for i in range(nx - 1):
            rising = frozenset((int(g[j, i]), int(g[j + 1, i + 1])))
            assert (rising in diagonals) == bool((i + j) & 1)
    # CreatePatch's loop (iy outer, ix inner): (0,0)->(1,0), (0,0)->(0,1), the even quad's falling diagonal, ...
    first = [tuple(sorted(ij[n] for n in l)) for l in links.nodes[:6].tolist()]
    assert first == [((0, 0), (1, 0)), ((0, 0), (0, 1)), ((0, 1), (1, 0)),
                     ((1, 0), (2, 0)), ((1, 0), (1, 1)), ((1, 0), (2, 1))]
    # the rest lengths are the flat sheet's, each link with its material's kLST
    np.testing.assert_allclose(links.rest_lengths, np.linalg.norm(
        MESH.rest[links.nodes[:, 0]] - MESH.rest[links.nodes[:, 1]], axis=1))
    settings = SheetSettings(structural_stiffness=0.3, bending_stiffness=0.2)
    s = build_links(MESH, settings)
    assert np.all(s.stiffness[~s.bending] == 0.3) and np.all(s.stiffness[s.bending] == 0.2)
    assert len(create_patch(MESH)[1]) == 2 * (nx - 1) * (ny - 1)


def test_both_diagonals_are_the_triangles_edges():
    links = build_links(MESH, SheetSettings(mesh="both_diagonals"))
    edges = {frozenset((int(t[a]), int(t[b]))) for t in MESH.triangles for a, b in ((0, 1), (1, 2), (2, 0))}
    structural = [frozenset(l) for l in links.nodes[~links.bending].tolist()]
    assert len(structural) == len(set(structural)) and set(structural) == edges
    assert edges == {frozenset(l) for l in MESH.links.tolist()}  # = the mesh's 2-neighbourhood links
    shuffled = build_links(MESH, SheetSettings(mesh="both_diagonals", shuffle_links=True))
    assert {frozenset(l) for l in shuffled.nodes.tolist()} == {frozenset(l) for l in links.nodes.tolist()}
    assert not np.array_equal(shuffled.nodes, links.nodes)


def test_strain_all_links_is_eq3_over_the_link_set():
    rng = np.random.default_rng(3)
    solver = SheetSolver(MESH, SheetSettings(), T_SHEET)
    p = solver.positions() + rng.normal(scale=0.004, size=(MESH.n_nodes, 3))
    rest, neighbours = {}, {i: set() for i in range(MESH.n_nodes)}
    for (a, b), l in zip(solver.links.nodes.tolist(), solver.links.rest_lengths):
        neighbours[a].add(b)
        neighbours[b].add(a)
        rest[a, b] = rest[b, a] = l
    brute = sum((np.linalg.norm(p[i] - p[j]) - rest[i, j]) ** 2 for i in neighbours for j in neighbours[i])
    s = solver.strain_all_links(p)
    assert s.V == pytest.approx(brute, rel=1e-10) and s.node_cost.sum() == pytest.approx(s.V, rel=1e-12)
    node_cost = [sum((np.linalg.norm(p[i] - p[j]) - rest[i, j]) ** 2 for j in neighbours[i]) for i in neighbours]
    np.testing.assert_allclose(s.node_cost, node_cost, rtol=1e-12, atol=1e-20)
    ratios = [np.linalg.norm(p[i] - p[j]) / rest[i, j] for i in neighbours for j in neighbours[i]]
    assert (s.max_stretch, s.min_stretch) == pytest.approx((max(ratios), min(ratios)), rel=1e-14)
    q = p.copy()
    q[7, 1] = np.nan  # a diverged node: no finite figure hides it
    bad = solver.strain_all_links(q)
    assert math.isnan(bad.V) and math.isnan(bad.max_stretch) and math.isnan(bad.min_stretch)
    with pytest.raises(ValueError, match="positions must have shape"):
        solver.strain_all_links(p[:-1])
    assert solver.strain_all_links().V == pytest.approx(0.0, abs=1e-20)  # the placed rest shape
    # without bending links, pybullet's link set is cloth.strain's: the same V
    plain = SheetSolver(MESH, SheetSettings(mesh="both_diagonals", bending=False), T_SHEET)
    assert plain.strain_all_links(p).V == pytest.approx(strain(MESH, p).V, rel=1e-12)


# -- the step against a transcription of btSoftBody's --------------------------------------------------


def _bullet_step(x, v, im, links, gravity, dt, kDP, iterations):
    """predictMotion, then solveConstraints' position iterations (PSolve_Links) and velocities, as written in
    btSoftBody.cpp, for one step, on lists; fixed nodes placed beforehand by the caller."""
    for i in range(len(x)):
        if im[i] > 0:
            v[i] = [v[i][c] + gravity[c] * dt for c in range(3)]
    q = [list(p) for p in x]
    for i in range(len(x)):
        x[i] = [x[i][c] + v[i][c] * dt for c in range(3)]
    for _ in range(iterations):
        for (a, b), rl, kLST in zip(links.nodes.tolist(), links.rest_lengths, links.stiffness):
            c0, c1 = (im[a] + im[b]) / kLST, rl * rl
            if c0 > 0:
                d = [x[b][c] - x[a][c] for c in range(3)]
                L2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
                k = (c1 - L2) / (c0 * (c1 + L2))
                x[a] = [x[a][c] - d[c] * (k * im[a]) for c in range(3)]
                x[b] = [x[b][c] + d[c] * (k * im[b]) for c in range(3)]
    vc = (1.0 / dt) * (1.0 - kDP)
    for i in range(len(x)):
        v[i] = [(x[i][c] - q[i][c]) * vc for c in range(3)]


@pytest.mark.parametrize("settings", [SheetSettings(floor_height=-math.inf),
                                      SheetSettings.pybullet_legacy(iterations=7, floor_height=-math.inf)],
                         ids=["authors", "pybullet"])
def test_compiled_step_is_bullets_step(settings):
    """On a small sheet with moving, turning carriers: the compiled step equals the transcription to rounding,
    and its wave schedule equals Bullet's sequential order bit for bit."""
    mesh = ClothMesh.build(ClothSpec(width=0.3, length=0.2, nu=7, nv=5, grasp_radius=0.05))
    solver = SheetSolver(mesh, settings, T_SHEET)
    sequential = SheetSolver(mesh, settings, T_SHEET, reschedule=False)
    start = _carriers_at_corners(mesh)
    for c, T in start.items():
        solver.attach(c, T)
        sequential.attach(c, T)
    x = solver.positions().tolist()
    v = [[0.0] * 3 for _ in x]
    grasp_local = {c: (mesh.patches[c], transform(np.linalg.inv(T), np.array(x)[mesh.patches[c]]))
                   for c, T in start.items()}
    for k in range(40):
        T_move = _pose([0.004 * k, 0.002 * k, -0.003 * k], _rot(2, 1.5 * k) @ _rot(0, k))
        poses = {c: T_move @ T for c, T in start.items()}
        for c, T in poses.items():
            nodes, local = grasp_local[c]
            for i, p in zip(nodes.tolist(), transform(T, local).tolist()):
                x[i], v[i] = p, [0.0, 0.0, 0.0]
            solver.move(c, T)
            sequential.move(c, T)
        _bullet_step(x, v, solver.inverse_masses, solver.links, (0.0, 0.0, settings.gravity_z),
                     settings.time_step, settings.damping, settings.iterations)
        solver.step()
        sequential.step()
    np.testing.assert_allclose(solver.positions(), np.array(x), rtol=0, atol=1e-12)
    np.testing.assert_allclose(solver.velocities(), np.array(v), rtol=0, atol=1e-9)
    assert np.array_equal(solver.positions(), sequential.positions())
    assert np.array_equal(solver.velocities(), sequential.velocities())


# -- against pybullet's legacy soft body -----------------------------------------------------------------


@pytest.mark.slow  # pybullet or whole nodes: the quick set stays under 2 minutes
@pytest.mark.parametrize("turn", [False, True], ids=["level", "rotated_carriers"])
def test_matches_pybullets_legacy_soft_body(turn):
    """pybullet's legacy soft body (BulletCloth, an empty world, 1/240 s) and our solver with pybullet's
    hard-coded settings, held the same way: hands and grippers 0.4 m apart and level, the parties 0.45 m apart
    (the sheet hangs), run to rest. With ``turn`` the hands pitch 30 deg about the held edge and the grippers
    yaw 15 deg: the patches follow the carriers' full pose."""
    client = new_client()
    client.setGravity(0.0, 0.0, -9.81)
    client.setTimeStep(1.0 / 240.0)
    bullet = BulletCloth(client, MESH, T_SHEET)
    ours = SheetSolver(MESH, SheetSettings.pybullet_legacy(floor_height=-math.inf), T_SHEET)
    start = _carriers_at_corners()
    for c, T in start.items():
        bullet.attach(c, T)
        ours.attach(c, T)
    # the first step with the sheet flat: Bullet sets its rest lengths at its first step (its anchors'
    # setMass flags them), so they must be the flat sheet's there as here
    bullet.before_step()
    client.stepSimulation()
    ours.step()
    goal = _grip(0.45, human_R=_rot(1, 30.0) if turn else np.eye(3), robot_R=_rot(2, 15.0) if turn else np.eye(3))
    worst_path = [0.0]

    def bullet_step(poses):
        for c, T in poses.items():
            bullet.move(c, T)
        bullet.before_step()
        client.stepSimulation()

    def compare(poses):
        worst_path[0] = max(worst_path[0], float(np.max(np.linalg.norm(bullet.positions() - ours.positions(), axis=1))))

    steps, last_second = 2400, 240  # 10 s: pybullet's sheet has no damping (kDP 0)
    _drive([bullet_step, _solver_stepper(ours), compare], start, goal, steps - last_second, ramp=120)
    p_before = bullet.positions()
    _drive([bullet_step, _solver_stepper(ours)], goal, goal, last_second, ramp=1)
    p_bullet, p_ours = bullet.positions(), ours.positions()
    client.disconnect()
    settled = float(np.max(np.linalg.norm(p_bullet - p_before, axis=1)))
    gap = float(np.max(np.linalg.norm(p_bullet - p_ours, axis=1)))
    V_bullet, V_ours = ours.strain_all_links(p_bullet).V, ours.strain_all_links(p_ours).V
    print(f"\npybullet match ({'rotated' if turn else 'level'} carriers): max node distance {gap * 1e3:.2e} mm at rest "
          f"({worst_path[0] * 1e3:.2e} mm on the way), V {V_ours:.6e} (ours) vs {V_bullet:.6e} (pybullet), "
          f"ratio {V_ours / V_bullet:.5f}; pybullet's sheet moved {settled * 1e3:.3f} mm in its last second")
    assert settled < 1e-3, "pybullet's sheet is not at rest"
    assert gap <= 2e-3 and worst_path[0] <= 2e-3
    assert V_ours == pytest.approx(V_bullet, rel=0.05)
    assert p_ours[:, 2].min() < Z - 0.05  # it hangs
    for c, (nodes, target) in ours.grasp_targets().items():  # the patches sit on their carriers
        np.testing.assert_allclose(p_ours[nodes], target, atol=1e-12)
        np.testing.assert_allclose(target, transform(goal[c], transform(np.linalg.inv(start[c]),
                                                                        MESH.rest[nodes] + [0, 0, Z])), atol=1e-12)


# -- floor, mass, settings, divergence -------------------------------------------------------------------


def test_sheet_dropped_onto_the_floor_stays_above_it():
    floor = 0.1
    T = np.eye(4)
    T[2, 3] = 0.45
    solver = SheetSolver(MESH, SheetSettings(floor_height=floor), T)
    start = _carriers_at_corners(T=T)
    for c, P in start.items():
        solver.attach(c, P)
    # the carriers come down fast to just above the floor and close in: most of the sheet lands on it
    goal = {c: _pose([0.15 if c.startswith("robot") else 0.35, P[1, 3], floor + 0.03]) for c, P in start.items()}
    free = solver.inverse_masses > 0
    lowest, on_floor = math.inf, 0
    for k in range(360):
        t = min(1.0, (k + 1) / 20)
        for c in start:
            solver.move(c, _between(start[c], goal[c], t))
        solver.step()
        p, v = solver.positions(), solver.velocities()
        lowest = min(lowest, float(p[free, 2].min()))
        touching = free & (p[:, 2] <= floor)
        on_floor = max(on_floor, int(touching.sum()))
        assert np.all(v[touching, 2] >= 0.0)
    print(f"\nfloor at {floor} m: lowest free node {lowest:.6f} m, up to {on_floor} nodes on the floor")
    assert lowest >= floor and on_floor > 100


def test_total_mass_does_not_change_the_motion():
    """Only inverse-mass ratios enter Bullet's step: a ten times heavier sheet, or its mass spread over all
    nodes first (pybullet's order), moves the same."""
    heavy = ClothMesh.build(ClothSpec(mass=5.0))
    solvers = [SheetSolver(MESH, SheetSettings(), T_SHEET), SheetSolver(heavy, SheetSettings(), T_SHEET),
               SheetSolver(MESH, SheetSettings(mass_over="all"), T_SHEET)]
    assert sum(solvers[0].masses) == pytest.approx(0.5) and sum(solvers[1].masses) == pytest.approx(5.0)
    assert sum(solvers[2].masses) < 0.5 and np.all(solvers[2].masses[MESH.grasped()] == 0)
    start = _carriers_at_corners()
    for s in solvers:
        for c, T in start.items():
            s.attach(c, T)
    _drive([_solver_stepper(s) for s in solvers], start, _grip(0.4), 240, ramp=60)
    for s in solvers[1:]:
        np.testing.assert_allclose(s.positions(), solvers[0].positions(), rtol=0, atol=1e-12)


@pytest.mark.parametrize("field, value", [("structural_stiffness", 0.0), ("structural_stiffness", 1.5),
                                          ("bending_stiffness", 0.0), ("iterations", 0), ("time_step", 0.0),
                                          ("time_step", 0.05), ("mesh", "quads"), ("damping", 1.5)])
def test_bad_settings_are_refused(field, value):
    with pytest.raises(ValueError, match=field) as err:
        SheetSettings(**{field: value})
    assert "\n" not in str(err.value)


def test_bad_sheets_are_refused():
    with pytest.raises(ValueError, match="grasp_radius"):
        SheetSolver(ClothMesh.build(ClothSpec(grasp_radius=1.0)), SheetSettings())  # every node held
    with pytest.raises(ValueError, match="mass"):
        ClothSpec(mass=0.0)
    spec = ClothSpec(nu=5, nv=5)
    object.__setattr__(spec, "mass", -1.0)  # past ClothSpec's own check: the solver checks again
    with pytest.raises(ValueError, match="mass"):
        SheetSolver(ClothMesh.build(spec), SheetSettings())


@pytest.mark.parametrize("fault", ["yank", "nan_pose"])
def test_divergence_is_reported_not_hidden(fault):
    solver = SheetSolver(MESH, SheetSettings(), T_SHEET)
    start = _carriers_at_corners()
    for c, T in start.items():
        solver.attach(c, T)
    for _ in range(10):
        solver.step()
    before, v_before = solver.positions(), solver.velocities()
    T = start["human_left"].copy()
    if fault == "yank":
        T[0, 3] += 100.0
    else:
        T[1, 3] = math.nan
    solver.move("human_left", T)
    with pytest.raises(SheetDiverged) as err:
        solver.step()
    expected = "over_stretched" if fault == "yank" else "non_finite"
    assert err.value.health.status == expected and solver.health.status == expected and not solver.health.ok
    assert np.array_equal(solver.positions(), before) and np.array_equal(solver.velocities(), v_before)
    assert np.all(np.isfinite(solver.positions()))
    with pytest.raises(SheetDiverged):  # it stays diverged
        solver.step()
    print(f"\n{fault}: {err.value}")


# -- the authors' sheet at the paper's grip ------------------------------------------------------------


def test_authors_sheet_at_the_papers_grip():
    """The authors' settings, hands level and 0.4 m apart, the grippers level with them and 0.4 m apart at a
    few distances from the hands: V (eq. 3 over all 9778 links) at rest."""
    rows = []
    for separation in (0.3, 0.4, 0.5, 0.6):
        solver = SheetSolver(MESH, SheetSettings(), T_SHEET)
        start = _carriers_at_corners()
        for c, T in start.items():
            solver.attach(c, T)
        _drive([_solver_stepper(solver)], start, _grip(separation), 480, ramp=60)
        p = solver.positions()
        s = solver.strain_all_links()
        stretch = np.linalg.norm(p[solver.links.nodes[:, 0]] - p[solver.links.nodes[:, 1]], axis=1) \
            / solver.links.rest_lengths
        rows.append((separation, s.V, Z - p[:, 2].min(), stretch.mean() - 1.0,
                     float(np.abs(solver.velocities()).max())))
    print("\nauthors' settings, hands and grippers level, 0.4 m apart each:")
    for separation, V, sag, mean_stretch, speed in rows:
        print(f"  parties {separation:.2f} m apart: V = {V:.4f} m^2 (paper's optimum {PAPER_V}), sag {sag:.3f} m, "
              f"mean link stretch {100 * mean_stretch:.1f} %, max speed {speed:.1e} m/s")
    assert all(speed < 1e-5 for *_, speed in rows)  # at rest
    best = min(V for _, V, *_ in rows)
    assert PAPER_V / 2.0 < best < 2.0 * PAPER_V
