"""The sheet: a 31 x 31 node mesh, its settings, its strain V(p) (eq. 3), and pybullet's soft body of it.

Pure module (numpy + pybullet, no rclpy), used by the fake BOW and by the offline planner; the sheet they
simulate is stepped by :mod:`~bow_sim_bridge.sheet_solver` with ``ClothSpec.solver``.

Mesh (fig. 1). Nodes on a regular grid over ``width`` x ``length`` [m]. ``ClothMesh.links`` are the 8 surrounding
nodes of each (structural links along the grid, shear links along both diagonals), as pybullet builds them
from four overlapping triangles per quad; the solver's own link set (the authors' one diagonal per quad plus
bending links two apart) is :func:`bow_sim_bridge.sheet_solver.build_links`.

Strain (eq. 3). ``V(p) = sum_i sum_{j in N_i} (|p_i - p_j| - l_ij)^2``: every link appears once from
each end, so V is twice the sum over links; the cost of node i is its inner sum, and the node costs
add up to V. Units: m^2.

pybullet's soft body (:class:`BulletCloth`) serves two ends only: the reference the solver is tested against
(pybullet hard-codes its own stiffness, bending and iterations, so it cannot run the authors' sheet), and, with
``kinematic``, a mesh the camera draws. Its grasp patches have zero inverse mass and are placed at
``T_world_carrier * p_carrier_node`` through ``resetMeshData``.
"""
from __future__ import annotations

import dataclasses
import math
import os
import tempfile
from dataclasses import dataclass, field

import numpy as np
import pybullet

CORNERS = ("robot_left", "robot_right", "human_left", "human_right")

MESHES = ("authors", "both_diagonals")
MASS_OVER = ("free", "all")
MAX_TIME_STEP = 1.0 / 30.0  # [s]

@dataclass(frozen=True)
class SheetSettings:
    """Solver settings. The defaults are the authors' sheet (``ClothSimImpl(31, 31, 0.6, 0.4, 0.5, 0.1, 0.1,
    0.1)``, 5 iterations at 1/120 s); the mesh, mass and grasp radius come from the ``ClothSpec``."""

    structural_stiffness: float = 0.1  # kLST of the structural and diagonal links, (0, 1]
    bending_stiffness: float = 0.1  # kLST of the bending links, (0, 1]
    damping: float = 0.1  # kDP, [0, 1]: the share of each step's velocity removed
    iterations: int = 5  # position iterations (Gauss-Seidel passes over the links) per step, >= 1
    time_step: float = 1.0 / 120.0  # [s], (0, 1/30]
    # "authors": CreatePatch, one diagonal per quad alternating with (ix + iy) parity;
    # "both_diagonals": the links pybullet's CreateFromTriMesh makes of ClothMesh.triangles (both diagonals)
    mesh: str = "authors"
    bending: bool = True  # generateBendingConstraints(2): links between nodes exactly two links apart
    # "free": setTotalMass over the non-grasped nodes (the authors); "all": over every node, then the
    # grasped ones zeroed (pybullet's order: setTotalMass in loadSoftBody, anchors afterwards)
    mass_over: str = "free"
    mass_from_faces: bool = False  # setTotalMass(m, fromfaces=true) as pybullet; False: equal node masses
    # pybullet's randomizeConstraints (CreateFromTriMesh's default call, for "both_diagonals", and
    # processDeformable's after the bending links): Bullet's fixed-seed shuffle of the link order
    shuffle_links: bool = False
    floor_height: float = 0.0  # [m] no free node below this world z; -inf for no floor
    max_stretch_abort: float = 10.0  # a link longer than this times its rest length: the sheet diverged
    gravity_z: float = -9.81  # [m/s^2] along world z

    def __post_init__(self):
        for name in ("structural_stiffness", "bending_stiffness"):
            value = getattr(self, name)
            if not 0.0 < value <= 1.0:
                raise ValueError(f"{name} (kLST) must be in (0, 1], got {value!r}")
        if not 0.0 <= self.damping <= 1.0:
            raise ValueError(f"damping (kDP) must be in [0, 1], got {self.damping!r}")
        if isinstance(self.iterations, bool) or not isinstance(self.iterations, (int, np.integer)) \
                or self.iterations < 1:
            raise ValueError(f"iterations must be an integer >= 1, got {self.iterations!r}")
        if not 0.0 < self.time_step <= MAX_TIME_STEP:
            raise ValueError(f"time_step must be in (0, 1/30] s, got {self.time_step!r}")
        if self.mesh not in MESHES:
            raise ValueError(f"mesh must be one of {MESHES}, got {self.mesh!r}")
        if self.mass_over not in MASS_OVER:
            raise ValueError(f"mass_over must be one of {MASS_OVER}, got {self.mass_over!r}")
        if math.isnan(self.floor_height) or self.floor_height == math.inf:
            raise ValueError(f"floor_height must be a height [m] or -inf (no floor), got {self.floor_height!r}")
        if not self.max_stretch_abort > 1.0:
            raise ValueError(f"max_stretch_abort must be > 1 (a stretch ratio), got {self.max_stretch_abort!r}")
        if not math.isfinite(self.gravity_z):
            raise ValueError(f"gravity_z must be finite [m/s^2], got {self.gravity_z!r}")

    @classmethod
    def pybullet_legacy(cls, **changes) -> "SheetSettings":
        """What pybullet's legacy soft body runs whatever loadSoftBody is given (``processDeformable``):
        the default material's kLST 1.0, a bending material of kLST 0.5 for generateBendingConstraints(2),
        20 position iterations, kDP left at 0 (``initDefaults``; kDF 0.5 is friction), links shuffled, mass
        from faces over every node; the links from ``ClothMesh.triangles``; 1/240 s (pybullet's default; Bullet
        casts it to float in ``btSoftMultiBodyDynamicsWorld::predictUnconstraintMotion``, 5e-8 relative, which
        moves no node by a measurable amount)."""
        base = dict(structural_stiffness=1.0, bending_stiffness=0.5, damping=0.0, iterations=20,
                    time_step=1.0 / 240.0, mesh="both_diagonals", bending=True, mass_over="all",
                    mass_from_faces=True, shuffle_links=True)
        base.update(changes)
        return cls(**base)


@dataclass(frozen=True)
class ClothSpec:
    """Parameters of the sheet. The defaults are the paper's sheet (section IV-A)."""

    width: float = 0.6  # [m] along the grid's u axis
    length: float = 0.4  # [m] along v
    nu: int = 31  # nodes along u
    nv: int = 31  # nodes along v
    mass: float = 0.5  # [kg] total (the authors' value)
    grasp_radius: float = 0.04  # [m] nodes this close to a corner are held with it (the authors' value)
    held_edge: str = "short"  # which edge the person holds: "short" (0.4 m) or "long" (0.6 m)
    collision_margin: float = 0.002  # [m] (pybullet's soft body, BulletCloth, only)
    solver: SheetSettings = SheetSettings()  # how the sheet is stepped (sheet_solver.SheetSolver)

    def __post_init__(self):
        if self.held_edge not in ("short", "long"):
            raise ValueError(f"held_edge must be 'short' or 'long', got {self.held_edge!r}")
        if self.nu < 2 or self.nv < 2 or self.width <= 0 or self.length <= 0 or self.mass <= 0:
            raise ValueError(f"invalid cloth spec {self}")

    @classmethod
    def from_dict(cls, d: dict) -> "ClothSpec":
        """The spec of ``dataclasses.asdict(spec)`` (a table's metadata, a process boundary)."""
        d = dict(d)
        if isinstance(d.get("solver"), dict):
            d["solver"] = SheetSettings(**d["solver"])
        return cls(**d)

    @property
    def edge_held(self) -> float:
        """Length [m] of the edge each party holds (the hand and gripper separation of the flat sheet)."""
        return min(self.width, self.length) if self.held_edge == "short" else max(self.width, self.length)

    @property
    def span(self) -> float:
        """Length [m] of the sheet between the robot's edge and the person's edge."""
        return max(self.width, self.length) if self.held_edge == "short" else min(self.width, self.length)


@dataclass(frozen=True)
class ClothMesh:
    """The sheet's rest shape in its own frame: x from the robot's edge (x = 0) to the person's
    (x = span), y along the held edges (robot_left and human_right at y > 0), z up; flat."""

    spec: ClothSpec
    rest: np.ndarray  # (N, 3) [m]
    links: np.ndarray  # (E, 2) node indices, each unordered pair once
    rest_lengths: np.ndarray  # (E,) [m]
    triangles: np.ndarray  # (T, 3): four per grid quad (both diagonals)
    corners: dict = field(default_factory=dict)  # corner name -> node index
    patches: dict = field(default_factory=dict)  # corner name -> node indices held with it
    grid: np.ndarray | None = None  # (ny, nx) node indices: node (i, j) of the grid is grid[j, i]

    @classmethod
    def build(cls, spec: ClothSpec = ClothSpec()) -> "ClothMesh":
        span_is_width = spec.span == spec.width
        nx, ny = (spec.nu, spec.nv) if span_is_width else (spec.nv, spec.nu)  # nodes along x, along y
        xs = np.linspace(0.0, spec.span, nx)
        ys = np.linspace(-spec.edge_held / 2.0, spec.edge_held / 2.0, ny)
        X, Y = np.meshgrid(xs, ys)  # node (i, j) at index j * nx + i
        rest = np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], axis=1)
        idx = np.arange(nx * ny).reshape(ny, nx)
        links = np.concatenate([
            np.stack([idx[:, :-1].ravel(), idx[:, 1:].ravel()], 1),  # along x
            np.stack([idx[:-1, :].ravel(), idx[1:, :].ravel()], 1),  # along y
            np.stack([idx[:-1, :-1].ravel(), idx[1:, 1:].ravel()], 1),  # diagonal
            np.stack([idx[1:, :-1].ravel(), idx[:-1, 1:].ravel()], 1),  # other diagonal
        ])
        a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
        triangles = np.concatenate([np.stack(t, 1) for t in ((a, b, c), (a, c, d), (a, b, d), (b, c, d))])
        # the parties face each other: the person's left hand holds the corner across from the robot's right
        corners = {"robot_right": int(idx[0, 0]), "robot_left": int(idx[-1, 0]),
                   "human_left": int(idx[0, -1]), "human_right": int(idx[-1, -1])}
        patches = {name: np.flatnonzero(np.linalg.norm(rest - rest[k], axis=1) <= spec.grasp_radius + 1e-9)
                   for name, k in corners.items()}
        rest_lengths = np.linalg.norm(rest[links[:, 0]] - rest[links[:, 1]], axis=1)
        return cls(spec, rest, links, rest_lengths, triangles, corners, patches, idx)

    @property
    def n_nodes(self) -> int:
        return len(self.rest)

    def grasped(self) -> np.ndarray:
        """Indices of every grasped node (the set G of fig. 1)."""
        return np.unique(np.concatenate(list(self.patches.values())))

    def write_obj(self, path: str) -> None:
        """The mesh as a Wavefront OBJ file (what pybullet's loadSoftBody reads)."""
        with open(path, "w", encoding="ascii") as f:
            f.writelines(f"v {x:.9f} {y:.9f} {z:.9f}\n" for x, y, z in self.rest)
            f.writelines(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in self.triangles)


@dataclass(frozen=True)
class Strain:
    """Eq. 3 evaluated on node positions."""

    V: float  # [m^2]
    node_cost: np.ndarray  # (N,) [m^2], sums to V
    max_stretch: float  # max |p_i - p_j| / l_ij over links
    min_stretch: float  # min of the same (compression)


def strain(mesh: ClothMesh, positions: np.ndarray) -> Strain:
    """V(p) of eq. 3, the per-node costs and the extreme edge stretch ratios for positions (N, 3)."""
    p = np.asarray(positions, dtype=float)
    if p.shape != mesh.rest.shape:
        raise ValueError(f"positions must have shape {mesh.rest.shape}, got {p.shape}")
    lengths = np.linalg.norm(p[mesh.links[:, 0]] - p[mesh.links[:, 1]], axis=1)
    e2 = (lengths - mesh.rest_lengths) ** 2
    cost = np.zeros(len(p))
    np.add.at(cost, mesh.links[:, 0], e2)
    np.add.at(cost, mesh.links[:, 1], e2)
    ratio = lengths / mesh.rest_lengths
    return Strain(float(cost.sum()), cost, float(ratio.max()), float(ratio.min()))


def transform(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Points (n, 3) mapped by a homogeneous transform (4, 4)."""
    return points @ T[:3, :3].T + T[:3, 3]


class BulletCloth:
    """The sheet as a legacy Bullet soft body in a pybullet client, held by four carriers.

    ``T_world_sheet`` (4, 4) places the flat rest shape at creation. ``attach(corner, T_world_carrier)``
    fixes the corner's patch to a carrier frame in the pose it has now; ``move(corner,
    T_world_carrier)`` sets where that carrier is; ``before_step()`` writes the patch nodes (call it
    before every ``stepSimulation``).
    """

    def __init__(self, client, mesh: ClothMesh, T_world_sheet: np.ndarray, kinematic: bool = False):
        """``kinematic``: every node anchored (inverse mass 0), so that a step moves no node: a mesh for drawing
        only, its nodes placed by :meth:`set_positions` (else pybullet's own stiff links would pull a sagging
        sheet towards their rest lengths at every sync step)."""
        self.client = client
        self.mesh = mesh
        self._flags = pybullet.MESH_DATA_SIMULATION_MESH
        start = transform(T_world_sheet, mesh.rest)
        # loadSoftBody reads a file; write the mesh already placed so node order and positions are exact
        placed = dataclasses.replace(mesh, rest=start)
        fd, path = tempfile.mkstemp(suffix=".obj", prefix="bow_cloth_")
        os.close(fd)
        try:
            placed.write_obj(path)
            self.body = client.loadSoftBody(
                path, basePosition=[0, 0, 0], scale=1.0, mass=mesh.spec.mass, useNeoHookean=0,
                useBendingSprings=1, useMassSpring=1, useSelfCollision=0, useFaceContact=1,
                frictionCoeff=0.5, collisionMargin=mesh.spec.collision_margin)
        finally:
            os.unlink(path)
        n, _ = client.getMeshData(self.body, -1, flags=self._flags)
        if n != mesh.n_nodes:
            raise RuntimeError(f"pybullet made {n} nodes of a {mesh.n_nodes}-node mesh")
        self._vertices = [[0.0, 0.0, 0.0] for _ in range(n)]  # resetMeshData's argument, reused (see set_positions)
        self._carrier_points = {}  # corner -> (patch nodes (k,), their positions in the carrier frame (k, 3))
        self._carriers = {}  # corner -> T_world_carrier (4, 4)
        self._dirty = False
        for idx in (range(mesh.n_nodes) if kinematic else mesh.grasped()):
            client.createSoftBodyAnchor(self.body, int(idx), -1, -1)  # inverse mass 0: moved only by us

    def positions(self) -> np.ndarray:
        """Node positions (N, 3) [m] in the world."""
        return np.asarray(self.client.getMeshData(self.body, -1, flags=self._flags)[1], dtype=float)

    def set_positions(self, p: np.ndarray) -> None:
        """Move every node to ``p`` (N, 3). pybullet 3.2.x's ``resetMeshData`` never releases the sequences it
        is given (~190 KB per call for this mesh), so the same Python lists
        are refilled in place and passed every time: nothing new is allocated that could leak."""
        for row, v in zip(self._vertices, p.tolist()):
            row[:] = v
        self.client.resetMeshData(self.body, vertices=self._vertices)

    def attach(self, corner: str, T_world_carrier: np.ndarray) -> None:
        nodes = self.mesh.patches[corner]
        T_inv = np.linalg.inv(T_world_carrier)
        self._carrier_points[corner] = (nodes, transform(T_inv, self.positions()[nodes]))
        self._carriers[corner] = np.array(T_world_carrier, dtype=float)

    def move(self, corner: str, T_world_carrier: np.ndarray) -> None:
        T = np.asarray(T_world_carrier, dtype=float)
        if not np.array_equal(T, self._carriers[corner]):
            self._carriers[corner] = T
            self._dirty = True

    def grasp_targets(self) -> dict:
        """corner -> (patch nodes, where they must be (k, 3)) for the carriers' current poses."""
        return {c: (nodes, transform(self._carriers[c], pts)) for c, (nodes, pts) in self._carrier_points.items()}

    def before_step(self) -> None:
        """Place the grasped nodes with their carriers (only when a carrier has moved)."""
        if not self._dirty:
            return
        # every node's position as Bullet has it, copied straight from its tuples into resetMeshData's reused
        # lists (no numpy round trip: that was half of this update's time), then the grasped nodes placed
        rows = self._vertices
        for row, v in zip(rows, self.client.getMeshData(self.body, -1, flags=self._flags)[1]):
            row[:] = v
        for nodes, target in self.grasp_targets().values():
            for i, v in zip(nodes.tolist(), target.tolist()):
                rows[i][:] = v
        self.client.resetMeshData(self.body, vertices=rows)
        self._dirty = False
