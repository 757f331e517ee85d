"""Static equilibrium of the sheet: the same nodes and links as the Bullet soft body, solved directly.

Bullet's position-based solver has no stiffness we can set; at equilibrium under gravity it behaves
like springs of one effective stiffness. We model the sheet as those springs,

    E(x) = sum_links k/2 (|x_i - x_j| - l_ij)^2 + sum_i m_i g z_i ,

with the grasp patches fixed, and minimise E over the free nodes by Newton's method with a sparse
Hessian (each link's block projected to positive semi-definite, so compressed links cannot make the
step uphill) and a backtracking line search, warm-started from the previous solution. ``k`` is calibrated so
that the static sag of the sheet held flat at its four corners equals the soft body's
(:func:`calibrate_stiffness`: k = 1574 N/m for the soft body's 3.5 cm at 1/240 s).

Not used by the table: measured against the soft body, the spring model's V falls monotonically as the
sheet slackens (its optimum is always on a constraint), while the soft body's V has an interior minimum
about 1.5 cm short of taut; and slack configurations buckle, where Newton needs many damped steps. The
planner therefore evaluates V in the soft body itself (:mod:`bow_cloth_planner.optimal_pose`). Kept, with
its tests (gradient and Hessian against finite differences, force balance), as the spring reference.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import spsolve

from bow_sim_bridge.cloth import ClothMesh, strain

G = 9.81


@dataclass
class StaticSheet:
    """The sheet's spring model. ``solve(fixed)`` -> equilibrium positions (N, 3)."""

    mesh: ClothMesh
    stiffness: float  # k [N/m]
    tolerance: float = 1e-10  # stop when the largest free-node force is below this [N]
    max_iterations: int = 100

    def __post_init__(self):
        self.node_mass = self.mesh.spec.mass / self.mesh.n_nodes
        self.fixed = self.mesh.grasped()
        self.free = np.setdiff1d(np.arange(self.mesh.n_nodes), self.fixed)
        self._warm = None
        self.evaluations = 0

    def energy(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        """E (scalar [J]) and dE/dx (N, 3) for positions x (N, 3)."""
        a, b = self.mesh.links[:, 0], self.mesh.links[:, 1]
        d = x[a] - x[b]
        l = np.linalg.norm(d, axis=1)
        e = l - self.mesh.rest_lengths
        E = 0.5 * self.stiffness * np.sum(e * e) + self.node_mass * G * np.sum(x[:, 2])
        f = (self.stiffness * e / np.maximum(l, 1e-12))[:, None] * d
        grad = np.zeros_like(x)
        np.add.at(grad, a, f)
        np.add.at(grad, b, -f)
        grad[:, 2] += self.node_mass * G
        return E, grad

    def hessian(self, x: np.ndarray, project: bool = True) -> sp.csr_matrix:
        """Sparse (3N, 3N) Hessian of E, each link block k[(1 - l0/l) I + (l0/l) u u^T]; with ``project``
        the first term is clamped at 0 (compressed links), which makes every block PSD."""
        a, b = self.mesh.links[:, 0], self.mesh.links[:, 1]
        d = x[a] - x[b]
        l = np.maximum(np.linalg.norm(d, axis=1), 1e-12)
        u = d / l[:, None]
        ratio = self.mesh.rest_lengths / l
        transverse = np.maximum(1.0 - ratio, 0.0) if project else 1.0 - ratio
        blocks = self.stiffness * (transverse[:, None, None] * np.eye(3)
                                   + ratio[:, None, None] * u[:, :, None] * u[:, None, :])  # (E, 3, 3)
        rows = (3 * a[:, None] + np.arange(3))[:, :, None].repeat(3, 2)
        cols_a = (3 * a[:, None] + np.arange(3))[:, None, :].repeat(3, 1)
        rows_b = (3 * b[:, None] + np.arange(3))[:, :, None].repeat(3, 2)
        cols_b = (3 * b[:, None] + np.arange(3))[:, None, :].repeat(3, 1)
        r = np.concatenate([rows, rows_b, rows, rows_b]).ravel()
        c = np.concatenate([cols_a, cols_b, cols_b, cols_a]).ravel()
        v = np.concatenate([blocks, blocks, -blocks, -blocks]).ravel()
        n = 3 * self.mesh.n_nodes
        return sp.csr_matrix((v, (r, c)), shape=(n, n))

    def solve(self, fixed_positions: np.ndarray, initial: np.ndarray | None = None) -> np.ndarray:
        """Equilibrium (N, 3) with the grasped nodes at ``fixed_positions`` (len(self.fixed), 3)."""
        x = np.array(initial if initial is not None else (self._warm if self._warm is not None else self.mesh.rest),
                     dtype=float)
        x[self.fixed] = fixed_positions
        dof = (3 * self.free[:, None] + np.arange(3)).ravel()
        E, g = self.energy(x)
        damping = 1e-6 * self.stiffness
        for _ in range(self.max_iterations):
            gf = g.ravel()[dof]
            if np.max(np.abs(gf)) < self.tolerance:
                break
            # exact Hessian near the solution (quadratic convergence), damped while it is not descending
            H = self.hessian(x, project=False)[dof][:, dof]
            while True:
                step = -spsolve((H + damping * sp.identity(len(dof))).tocsc(), gf)
                if np.all(np.isfinite(step)) and gf @ step < 0:
                    break
                damping *= 10.0
                if damping > 1e12 * self.stiffness:  # no damping makes it descend: the state is not finite
                    raise FloatingPointError("the sheet's Newton step has no descent direction")
            t = 1.0
            while True:  # backtracking (Armijo)
                trial = x.copy()
                trial.reshape(-1)[dof] += t * step
                E_new, g_new = self.energy(trial)
                if E_new <= E + 1e-4 * t * gf @ step or t < 1e-8:
                    break
                t *= 0.5
            x, E, g = trial, E_new, g_new
            damping = max(damping * (0.3 if t == 1.0 else 3.0), 1e-9 * self.stiffness)
        self._warm = x.copy()
        self.evaluations += 1
        return x

    def V(self, fixed_positions: np.ndarray) -> float:
        return strain(self.mesh, self.solve(fixed_positions)).V


def flat_patch_positions(mesh: ClothMesh, T_world_sheet: np.ndarray) -> np.ndarray:
    """Grasped nodes of the flat rest sheet placed by ``T_world_sheet``, in ``mesh.grasped()`` order."""
    rest = mesh.rest[mesh.grasped()]
    return rest @ T_world_sheet[:3, :3].T + T_world_sheet[:3, 3]


def calibrate_stiffness(mesh: ClothMesh, target_sag: float, lo: float = 1.0, hi: float = 1e5) -> float:
    """The spring stiffness [N/m] at which the sheet held flat at its four corners sags ``target_sag`` [m]."""
    fixed = flat_patch_positions(mesh, np.eye(4))
    for _ in range(40):
        k = np.sqrt(lo * hi)
        sag = -StaticSheet(mesh, k).solve(fixed)[:, 2].min()
        lo, hi = (lo, k) if sag < target_sag else (k, hi)
        if hi / lo < 1.01:
            break
    return float(np.sqrt(lo * hi))
