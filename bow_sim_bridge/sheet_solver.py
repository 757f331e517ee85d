"""The sheet as Bullet's legacy soft body steps it, compiled with numba: the authors' cloth without pybullet.

Pure module (numpy + numba; no rclpy, no pybullet). :class:`SheetSolver` has the grasp API of
:class:`~bow_sim_bridge.cloth.BulletCloth` (``attach``, ``move``, ``positions``, ``set_positions``,
``grasp_targets``), with ``step()`` in place of ``before_step(); stepSimulation()``.

Why. pybullet's legacy soft body hard-codes its own solver settings (structural kLST 1.0, bending kLST 0.5,
20 iterations, no damping, shuffled links: ``PhysicsServerCommandProcessor.cpp``, ``processDeformable``) and
ignores the stiffness arguments, so it cannot run the paper's sheet (kLST 0.1 for both link kinds, 5
iterations, kDP 0.1, 1/120 s: the authors' ``cloth-sim``, ``ClothSimImpl``). This module runs that step with
any settings; :meth:`SheetSettings.pybullet_legacy` reproduces pybullet's, which is how the tests hold it to pybullet.

The step (bulletphysics/bullet3 ``src/BulletSoftBody/btSoftBody.cpp``), per time step dt:

* predict (``predictMotion``): free nodes ``v += g dt``; every node ``q = x; x += v dt``. Bullet's
  ``m_maxDisplacement`` clamp acts only on the velocity change from accumulated forces ``m_f`` (aero,
  pressure, volume), not on gravity, which ``addVelocity`` adds before it; both sheets have no such forces,
  so the clamp never acts and is not modelled.
* ``iterations`` Gauss-Seidel passes over the links in Bullet's order (``solveConstraints`` with the
  ``Positions`` preset: Anchors, RContacts, SContacts, then ``PSolve_Links``, all empty here but the links):
  ``d = x_b - x_a``, ``k = (c1 - |d|^2) / (c0 (c1 + |d|^2))`` with ``c0 = (im_a + im_b) / kLST``,
  ``c1 = rest^2``; ``x_a -= d k im_a``, ``x_b += d k im_b``. Links between two fixed nodes (c0 = 0) skipped.
* velocities: ``v = (x - q) (1 - kDP) / dt`` for every node.
* floor (ours; the authors' sheet collided with nothing): after each pass no free node is below
  ``floor_height``; a free node on the floor loses its downward velocity. No friction, no collision margin
  (Bullet's margin, the authors' 0.001 m and ``ClothSpec.collision_margin``, only matters for contacts,
  which neither the authors' sheet nor pybullet's held sheet has); grasped nodes go where their carriers
  put them, below the floor too.

Grasps. Every node of a corner's patch (``ClothMesh.patches``: within ``grasp_radius`` of the corner) has
inverse mass 0 from the start, as ``BulletCloth``'s anchors; once attached it is placed every step at
``T_world_carrier * p_carrier_node`` (the full rigid transform) before the prediction, velocity 0: what the
authors' code and ``BulletCloth.before_step`` + ``resetMeshData`` do.

Mass. Only the ratios of the inverse masses enter the step (c0 and im scale together), so neither the
total mass nor ``mass_over`` changes the motion (they change ``masses``); how the mass is spread does
(~1 cm at pybullet's settings). ``CreatePatch`` gives every node mass 1 and the authors' ``setTotalMass(m)``
spread m over the free nodes; pybullet calls ``setTotalMass(m, fromfaces=true)`` (node mass proportional to
the area of its faces) before its anchors zero the grasped nodes.

Speed. The links are not run in Bullet's sequence but in *waves*: a link's wave is one more than the
latest wave of any earlier link (in Bullet's order) that shares a node with it. Links in one wave share no
node, and every node still sees its links in Bullet's order, so the pass gives bitwise the same positions
as the sequential one (the tests check this) while the processor overlaps the independent links instead of
waiting on each one: 0.59 ms -> 0.25 ms per step for the authors' sheet on this 2-core machine (median,
four carriers moved every step; pybullet's legacy sheet took 2.6 ms in the same process). The only other
liberty: fused multiply-adds (``fastmath={"contract"}``: ~1e-15 m per step from Bullet's rounding). All the
arrays are allocated once; one kernel call does grasps, prediction, iterations, velocities, floor and checks.

Units: m, s, kg. Node arrays are (N, 3) float64 in the world frame; N = ``mesh.n_nodes``.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numba
import numpy as np

from bow_sim_bridge.cloth import ClothMesh, ClothSpec, SheetSettings, Strain, transform

_jit_fma = numba.njit(cache=True, nogil=True, fastmath={"contract"})  # FMA only: NaN checks stay valid

OK, NON_FINITE, OVER_STRETCHED = 0, 1, 2
_STATUS = {OK: "ok", NON_FINITE: "non_finite", OVER_STRETCHED: "over_stretched"}


def check_sheet(mesh: ClothMesh) -> None:
    """Raise ValueError (one line naming the ClothSpec field) if the sheet cannot be simulated: a mass that is
    not > 0, or a grasp radius that holds every node (nothing would move)."""
    spec = mesh.spec
    if not (math.isfinite(spec.mass) and spec.mass > 0.0):
        raise ValueError(f"mass (ClothSpec.mass) must be > 0 kg, got {spec.mass!r}")
    if len(mesh.grasped()) >= mesh.n_nodes:
        raise ValueError(f"grasp_radius (ClothSpec.grasp_radius) {spec.grasp_radius!r} m holds all "
                         f"{mesh.n_nodes} nodes: it must leave at least one node free")


# ----------------------------------------------------------------------------------------------------------
# links in Bullet's order


@dataclass(frozen=True)
class SheetLinks:
    """The soft body's links in Bullet's creation order (then shuffled if the settings say so)."""

    nodes: np.ndarray  # (E, 2) int64 node indices
    rest_lengths: np.ndarray  # (E,) [m] on the flat rest shape
    stiffness: np.ndarray  # (E,) kLST of each link's material
    bending: np.ndarray  # (E,) bool: a generateBendingConstraints link (else structural or diagonal)
    faces: np.ndarray  # (F, 3) the soft body's faces (what setTotalMass(m, fromfaces=true) weighs)

    def __len__(self) -> int:
        return len(self.nodes)


def create_patch(mesh: ClothMesh) -> tuple[np.ndarray, np.ndarray]:
    """``btSoftBodyHelpers::CreatePatch(..., gendiags=true)`` over the mesh's grid: links (S, 2), faces (F, 3).

    Our x (``grid[j, i]``: i from the robot's edge to the person's) plays Bullet's ix and our y (j) its iy, so
    Bullet's node index ``IDX(ix, iy) = iy * rx + ix`` is our node index. For iy, then ix: a link to
    (ix + 1, iy), one to (ix, iy + 1), and the quad's diagonal (ix, iy)-(ix + 1, iy + 1) if ix + iy is odd,
    else (ix + 1, iy)-(ix, iy + 1); the quad's two faces with it."""
    g = mesh.grid
    ry, rx = g.shape
    links, faces = [], []
    for iy in range(ry):
        for ix in range(rx):
            mdx, mdy = ix + 1 < rx, iy + 1 < ry
            if mdx:
                links.append((g[iy, ix], g[iy, ix + 1]))
            if mdy:
                links.append((g[iy, ix], g[iy + 1, ix]))
            if mdx and mdy:
                # IDX(ix, iy), IDX(ix + 1, iy), IDX(ix, iy + 1), IDX(ix + 1, iy + 1)
                n00, n10, n01, n11 = g[iy, ix], g[iy, ix + 1], g[iy + 1, ix], g[iy + 1, ix + 1]
                if (ix + iy) & 1:
                    faces += [(n00, n10, n11), (n00, n11, n01)]
                    links.append((n00, n11))
                else:
                    faces += [(n01, n00, n10), (n01, n10, n11)]
                    links.append((n10, n01))
    return np.array(links, dtype=np.int64), np.array(faces, dtype=np.int64)


def create_from_tri_mesh(triangles: np.ndarray) -> np.ndarray:
    """``btSoftBodyHelpers::CreateFromTriMesh``'s links (S, 2), before its shuffle: for each triangle
    (i0, i1, i2), its edges (i2, i0), (i0, i1), (i1, i2), each the first time it is met."""
    seen, links = set(), []
    for tri in np.asarray(triangles).tolist():
        for j, k in ((2, 0), (0, 1), (1, 2)):
            a, b = tri[j], tri[k]
            if (a, b) not in seen:
                seen.add((a, b))
                seen.add((b, a))
                links.append((a, b))
    return np.array(links, dtype=np.int64)


def randomize_order(count: int) -> np.ndarray:
    """The permutation ``btSoftBody::randomizeConstraints`` applies to ``count`` links: for i in order, swap
    link i with link ``NEXTRAND % count`` (an LCG, seed 243703). Returns p with shuffled[m] = original[p[m]]."""
    p = list(range(count))
    seed = 243703
    for i in range(count):
        seed = (1664525 * seed + 1013904223) & 0xFFFFFFFF
        r = seed % count
        p[i], p[r] = p[r], p[i]
    return np.array(p, dtype=np.int64)


def bending_pairs(structural: np.ndarray, n_nodes: int) -> np.ndarray:
    """``generateBendingConstraints(2)``: every pair of nodes two links apart and not linked, in its order
    (for j, then i > j: the link (i, j)). (B, 2)."""
    neighbours = [set() for _ in range(n_nodes)]
    for a, b in structural.tolist():
        neighbours[a].add(b)
        neighbours[b].add(a)
    pairs = set()
    for k in range(n_nodes):
        around = sorted(neighbours[k])
        for u in around:
            for w in around:
                if u > w and u not in neighbours[w]:
                    pairs.add((u, w))
    out = np.array(sorted(pairs, key=lambda ij: (ij[1], ij[0])), dtype=np.int64)
    return out.reshape(-1, 2)


def build_links(mesh: ClothMesh, settings: SheetSettings) -> SheetLinks:
    """The links of ``mesh`` as Bullet makes them under ``settings`` (mesh, bending, shuffle_links), with the
    rest lengths of the flat rest shape (Bullet's ``resetLinkRestLengths`` at the first step, before any
    grasp has moved) and each link's kLST."""
    if settings.mesh == "authors":
        structural, faces = create_patch(mesh)
    else:
        faces = np.asarray(mesh.triangles, dtype=np.int64)
        structural = create_from_tri_mesh(faces)
        if settings.shuffle_links:  # CreateFromTriMesh(..., randomizeConstraints=true), pybullet's call
            structural = structural[randomize_order(len(structural))]
    bend = bending_pairs(structural, mesh.n_nodes) if settings.bending else np.zeros((0, 2), np.int64)
    nodes = np.concatenate([structural, bend])
    is_bending = np.r_[np.zeros(len(structural), bool), np.ones(len(bend), bool)]
    if settings.shuffle_links:  # processDeformable's randomizeConstraints(), over every link
        p = randomize_order(len(nodes))
        nodes, is_bending = nodes[p], is_bending[p]
    stiffness = np.where(is_bending, settings.bending_stiffness, settings.structural_stiffness)
    rest = np.linalg.norm(mesh.rest[nodes[:, 0]] - mesh.rest[nodes[:, 1]], axis=1)
    return SheetLinks(nodes, rest, stiffness, is_bending, faces)


def node_masses(mesh: ClothMesh, links: SheetLinks, settings: SheetSettings) -> np.ndarray:
    """Node masses (N,) [kg]: the grasped nodes 0, the free ones summing to ``mesh.spec.mass`` (mass_over
    "free") or to the free nodes' share of it (mass_over "all": pybullet spreads it over every node first)."""
    n = mesh.n_nodes
    if settings.mass_from_faces:  # setTotalMass(m, true): each node weighs the (twice) areas of its faces
        r = mesh.rest
        f = links.faces
        twice_area = np.linalg.norm(np.cross(r[f[:, 1]] - r[f[:, 0]], r[f[:, 2]] - r[f[:, 0]]), axis=1)
        weight = np.zeros(n)
        for c in range(3):
            np.add.at(weight, f[:, c], twice_area)
    else:  # CreatePatch / CreateFromTriMesh: mass 1 each
        weight = np.ones(n)
    grasped = mesh.grasped()
    if settings.mass_over == "free":
        weight[grasped] = 0.0
        m = weight * (mesh.spec.mass / weight.sum())
    else:
        m = weight * (mesh.spec.mass / weight.sum())
        m[grasped] = 0.0
    return m


def gauss_seidel_waves(nodes: np.ndarray, n_nodes: int) -> np.ndarray:
    """Each link's wave (E,): one more than the latest wave of an earlier link sharing a node with it.

    Running the links wave by wave (stable within a wave) changes no result of a sequential Gauss-Seidel pass:
    links of one wave share no node, and each node meets its links in the original order."""
    last = [-1] * n_nodes
    wave = []
    for a, b in np.asarray(nodes).tolist():
        w = max(last[a], last[b]) + 1
        wave.append(w)
        last[a] = last[b] = w
    return np.array(wave, dtype=np.int64)


# ----------------------------------------------------------------------------------------------------------
# the compiled step


@_jit_fma
def sheet_step(state, inv_mass, link_nodes, link_coeffs, grasp_nodes, grasp_carrier, grasp_local, carriers,
               params, iterations, report):
    """One time step of the sheet, in place. Returns a status: 0 ok, 1 a position is not finite, 2 a link is
    longer than ``max_stretch_abort`` times its rest length; on 1 or 2 positions and velocities are put back
    to what they were before the step.

    state (5, N, 3): positions x [m], velocities v [m/s], the step's start q, and the backups of x and v.
    inv_mass (N,) [1/kg] (0: grasped). link_nodes (E, 2) int32 (a, b) and link_coeffs (E, 4): c1 = rest^2
    [m^2], w_a = im_a kLST / (im_a + im_b), w_b likewise, 1 / c1; only links with a free node, in run order.
    grasp_nodes (G,), grasp_carrier (G,) (the carrier's index in ``carriers``, -1: not attached), grasp_local
    (G, 3) [m] (the node in its carrier's frame), carriers (C, 4, 4) T_world_carrier.
    params (7,): g (3) [m/s^2], dt [s], kDP, floor height [m] (-inf: none), max_stretch_abort.
    report (1,) out: the largest |d| / rest over the links in the last pass (before that pass corrects them).

    Bullet's k im_a = (c1 - L^2) / (c0 (c1 + L^2)) im_a is written (c1 - L^2) / (c1 + L^2) w_a: one division
    and the per-link constants folded in (the same numbers to rounding)."""
    x, v, q, x_back, v_back = state[0], state[1], state[2], state[3], state[4]
    n = x.shape[0]
    n_links = link_nodes.shape[0]
    dt = params[3]
    floor = params[5]
    has_floor = floor > -math.inf
    for i in range(n):
        for c in range(3):
            x_back[i, c] = x[i, c]
            v_back[i, c] = v[i, c]
    for g in range(grasp_nodes.shape[0]):  # the grasped nodes where their carriers hold them, at rest
        k = grasp_carrier[g]
        if k < 0:
            continue
        i = grasp_nodes[g]
        for r in range(3):
            x[i, r] = (carriers[k, r, 0] * grasp_local[g, 0] + carriers[k, r, 1] * grasp_local[g, 1]
                       + carriers[k, r, 2] * grasp_local[g, 2] + carriers[k, r, 3])
            v[i, r] = 0.0
    gx, gy, gz = params[0] * dt, params[1] * dt, params[2] * dt
    for i in range(n):  # predictMotion
        if inv_mass[i] > 0.0:
            v[i, 0] += gx
            v[i, 1] += gy
            v[i, 2] += gz
        for c in range(3):
            q[i, c] = x[i, c]
            x[i, c] += v[i, c] * dt
    worst = 0.0
    for it in range(iterations):  # PSolve_Links, iterations times
        last = it == iterations - 1
        for e in range(n_links):
            a, b = link_nodes[e, 0], link_nodes[e, 1]
            c1 = link_coeffs[e, 0]
            d0 = x[b, 0] - x[a, 0]
            d1 = x[b, 1] - x[a, 1]
            d2 = x[b, 2] - x[a, 2]
            l2 = d0 * d0 + d1 * d1 + d2 * d2
            if last:
                worst = max(worst, l2 * link_coeffs[e, 3])
            r = (c1 - l2) / (c1 + l2)
            ka = r * link_coeffs[e, 1]
            kb = r * link_coeffs[e, 2]
            x[a, 0] -= d0 * ka
            x[a, 1] -= d1 * ka
            x[a, 2] -= d2 * ka
            x[b, 0] += d0 * kb
            x[b, 1] += d1 * kb
            x[b, 2] += d2 * kb
        if has_floor:
            for i in range(n):
                if inv_mass[i] > 0.0 and x[i, 2] < floor:
                    x[i, 2] = floor
    s = (1.0 - params[4]) / dt
    finite = True
    for i in range(n):
        for c in range(3):
            v[i, c] = (x[i, c] - q[i, c]) * s
            if not math.isfinite(x[i, c]):
                finite = False
        if has_floor and inv_mass[i] > 0.0 and x[i, 2] <= floor and v[i, 2] < 0.0:
            v[i, 2] = 0.0
    report[0] = math.sqrt(worst)
    limit = params[6]
    status = 0
    if not finite:
        status = 1
    elif not worst <= limit * limit:  # NaN in a length counts as too long
        status = 2
    if status != 0:
        for i in range(n):
            for c in range(3):
                x[i, c] = x_back[i, c]
                v[i, c] = v_back[i, c]
    return status


# ----------------------------------------------------------------------------------------------------------
# the solver


@dataclass(frozen=True)
class SheetHealth:
    """How the last step went."""

    status: str  # "ok", "non_finite" (a position was NaN or inf), "over_stretched" (a link past the limit)
    step: int  # steps taken before this one
    max_stretch: float  # largest |p_a - p_b| / rest over the links in the last pass (before its correction)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def message(self) -> str:
        if self.ok:
            return f"sheet ok at step {self.step}: max stretch {self.max_stretch:.3f}"
        what = ("a node position became non-finite (NaN or inf)" if self.status == "non_finite"
                else f"a link stretched to {self.max_stretch:.3g} times its rest length")
        return f"sheet diverged at step {self.step}: {what}; the state is the one before that step"


class SheetDiverged(RuntimeError):
    """The sheet's step failed (see :class:`SheetHealth`); positions and velocities are those before the
    failed step. The solver stays diverged: every later ``step()`` raises again."""

    def __init__(self, health: SheetHealth):
        super().__init__(health.message())
        self.health = health


class SheetSolver:
    """The sheet stepped by :func:`sheet_step`, held by up to four carriers, in the world frame.

    ``SheetSolver(mesh, settings, T_world_sheet)`` (settings None: the mesh's ``ClothSpec.solver``) places the flat
    rest shape with ``T_world_sheet`` (4, 4);
    the grasped nodes (``mesh.patches``) are fixed from then on. ``attach(corner, T_world_carrier)`` ties a
    corner's patch to a carrier frame in the pose it has now, ``move(corner, T_world_carrier)`` sets where that
    carrier is, ``step()`` advances one ``settings.time_step``.

    Rest lengths are the flat sheet's. Bullet takes them from wherever the nodes are at its first step (the
    anchors' ``setMass`` flags ``m_bUpdateRtCst``), so a ``BulletCloth`` compared with this solver must take
    its first step before any carrier moves.

    ``reschedule=False`` runs the links in Bullet's sequence instead of the equivalent waves (slower; for tests).
    """

    def __init__(self, mesh: ClothMesh, settings: SheetSettings | None = None,
                 T_world_sheet: np.ndarray = np.eye(4), *, reschedule: bool = True):
        check_sheet(mesh)
        settings = mesh.spec.solver if settings is None else settings
        self.mesh, self.settings = mesh, settings
        self.links = build_links(mesh, settings)
        self.masses = node_masses(mesh, self.links, settings)  # (N,) [kg], 0 for grasped nodes
        n = mesh.n_nodes
        im = np.zeros(n)
        free = self.masses > 0.0
        im[free] = 1.0 / self.masses[free]
        self.inverse_masses = im
        a, b = self.links.nodes[:, 0], self.links.nodes[:, 1]
        im_sum = im[a] + im[b]
        run = np.flatnonzero(im_sum > 0.0)  # c0 = 0: two fixed nodes, skipped by Bullet
        if reschedule:
            run = run[np.argsort(gauss_seidel_waves(self.links.nodes[run], n), kind="stable")]
        c1 = self.links.rest_lengths[run] ** 2
        k = self.links.stiffness[run]
        self._link_nodes = np.ascontiguousarray(self.links.nodes[run], dtype=np.int32)
        self._link_coeffs = np.ascontiguousarray(np.stack(
            [c1, im[a[run]] * k / im_sum[run], im[b[run]] * k / im_sum[run], 1.0 / c1], axis=1))
        self._state = np.zeros((5, n, 3))
        self._state[0] = transform(np.asarray(T_world_sheet, dtype=float), mesh.rest)
        self._corners = list(mesh.patches)
        self._corner_index = {c: k_ for k_, c in enumerate(self._corners)}
        self._grasp_nodes = np.concatenate([mesh.patches[c] for c in self._corners]).astype(np.int64)
        self._grasp_corner = np.concatenate([np.full(len(mesh.patches[c]), k_, np.int64)
                                             for k_, c in enumerate(self._corners)])
        self._grasp_carrier = np.full(len(self._grasp_nodes), -1, dtype=np.int64)
        self._grasp_local = np.zeros((len(self._grasp_nodes), 3))
        self._carriers = np.tile(np.eye(4), (len(self._corners), 1, 1))
        self._attached = set()
        s = settings
        self._params = np.array([0.0, 0.0, s.gravity_z, s.time_step, s.damping, s.floor_height,
                                 s.max_stretch_abort])
        self._report = np.zeros(1)
        self.steps = 0
        self.health = SheetHealth("ok", 0, 1.0)

    # -- grasps (BulletCloth's API) ---------------------------------------------------------------------

    def attach(self, corner: str, T_world_carrier: np.ndarray) -> None:
        """Tie ``corner``'s patch to a carrier whose pose is ``T_world_carrier`` (4, 4) now."""
        k = self._corner_index[corner]
        T = np.array(T_world_carrier, dtype=float)
        rows = self._grasp_corner == k
        self._grasp_local[rows] = transform(np.linalg.inv(T), self._state[0][self._grasp_nodes[rows]])
        self._grasp_carrier[rows] = k
        self._carriers[k] = T
        self._attached.add(k)

    def move(self, corner: str, T_world_carrier: np.ndarray) -> None:
        """Where ``corner``'s carrier is now (4, 4); its patch follows at the next ``step()``."""
        k = self._corner_index[corner]
        if k not in self._attached:
            raise KeyError(f"{corner} is not attached: attach it before moving it")
        self._carriers[k] = T_world_carrier

    def grasp_targets(self) -> dict:
        """corner -> (patch nodes (k,), where their carrier holds them (k, 3) [m]) for the attached corners."""
        out = {}
        for k, c in enumerate(self._corners):
            rows = self._grasp_carrier == k
            if rows.any():
                out[c] = (self._grasp_nodes[rows], transform(self._carriers[k], self._grasp_local[rows]))
        return out

    # -- stepping -----------------------------------------------------------------------------------------

    def step(self) -> SheetHealth:
        """Advance one time step. Returns the step's :class:`SheetHealth`; raises :class:`SheetDiverged`
        (state left as before the step) if a position became non-finite or a link over-stretched."""
        if not self.health.ok:
            raise SheetDiverged(self.health)
        status = sheet_step(self._state, self.inverse_masses, self._link_nodes, self._link_coeffs,
                            self._grasp_nodes, self._grasp_carrier, self._grasp_local, self._carriers,
                            self._params, int(self.settings.iterations), self._report)
        self.health = SheetHealth(_STATUS[status], self.steps, float(self._report[0]))
        if status != OK:
            raise SheetDiverged(self.health)
        self.steps += 1
        return self.health

    @property
    def time(self) -> float:
        """Simulated time [s] since construction."""
        return self.steps * self.settings.time_step

    # -- state ----------------------------------------------------------------------------------------------

    def positions(self) -> np.ndarray:
        """Node positions (N, 3) [m] in the world: a copy."""
        return self._state[0].copy()

    def velocities(self) -> np.ndarray:
        """Node velocities (N, 3) [m/s] after the last step: a copy."""
        return self._state[1].copy()

    def set_positions(self, p: np.ndarray) -> None:
        """Move every node to ``p`` (N, 3) [m], keeping velocities (as ``resetMeshData``). Attached patches go
        back to their carriers at the next step."""
        p = np.asarray(p, dtype=float)
        if p.shape != self._state[0].shape:
            raise ValueError(f"positions must have shape {self._state[0].shape}, got {p.shape}")
        self._state[0] = p

    def strain_all_links(self, positions: np.ndarray | None = None) -> Strain:
        """Eq. 3 over the solver's whole link set (structural, diagonal and bending: the paper's
        2-neighbourhood): V = sum over nodes of sum over their linked nodes of (|p_i - p_j| - l_ij)^2, i.e.
        twice the sum over links [m^2], with the per-node costs and stretch extremes (as ``cloth.strain``)."""
        p = self._state[0] if positions is None else np.ascontiguousarray(positions, dtype=float)
        if p.shape != self._state[0].shape:
            raise ValueError(f"positions must have shape {self._state[0].shape}, got {p.shape}")
        cost = np.empty(len(p))
        top, bottom = link_strain(p, self.links.nodes, self.links.rest_lengths, cost)
        return Strain(float(cost.sum()), cost, top, bottom)


@numba.njit(cache=True, nogil=True)
def link_strain(p, nodes, rest, cost):
    """Eq. 3's terms in one pass over the links (numpy's gathers and bincounts took ~0.8 ms for the authors' sheet,
    60 times a sim second on the physics thread). p (N, 3) [m], nodes (L, 2) int, rest (L,) [m]; writes each node's
    sum of its links' (|p_i - p_j| - l_ij)^2 into cost (N,) [m^2] and returns (max, min) of |p_i - p_j| / l_ij
    (NaN if any length is)."""
    cost[:] = 0.0
    top, bottom, nan = -np.inf, np.inf, False
    for k in range(nodes.shape[0]):
        a, b = nodes[k, 0], nodes[k, 1]
        dx, dy, dz = p[a, 0] - p[b, 0], p[a, 1] - p[b, 1], p[a, 2] - p[b, 2]
        length = math.sqrt(dx * dx + dy * dy + dz * dz)
        e = length - rest[k]
        cost[a] += e * e
        cost[b] += e * e
        ratio = length / rest[k]
        nan |= ratio != ratio
        top, bottom = max(top, ratio), min(bottom, ratio)
    return (np.nan, np.nan) if nan else (top, bottom)


def warm_up() -> float:
    """Compile (or load from numba's cache) :func:`sheet_step` and :func:`link_strain` on a tiny sheet so that no
    physics tick waits for them. Returns the seconds it took: ~seconds the first time after a change of this file,
    well under one after."""
    t0 = time.perf_counter()
    solver = SheetSolver(ClothMesh.build(ClothSpec(nu=5, nv=5, grasp_radius=0.0)), SheetSettings())
    solver.step()
    solver.strain_all_links()
    return time.perf_counter() - t0
