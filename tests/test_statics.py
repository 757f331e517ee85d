"""The sheet's static spring model: derivatives against finite differences, equilibrium by force balance."""
import numpy as np
import pytest

from bow_cloth_planner.statics import StaticSheet, flat_patch_positions
from bow_sim_bridge.cloth import ClothMesh, ClothSpec

MESH = ClothMesh.build(ClothSpec(nu=7, nv=6))  # small: finite differences over every coordinate


def test_gradient_and_hessian_match_finite_differences():
    rng = np.random.default_rng(0)
    sheet = StaticSheet(MESH, 1500.0)
    x = MESH.rest + rng.normal(scale=0.01, size=MESH.rest.shape)
    E, g = sheet.energy(x)
    H = sheet.hessian(x, project=False).toarray()
    h = 1e-6
    for i in range(x.size):
        d = np.zeros(x.size)
        d[i] = h
        Ep, gp = sheet.energy(x + d.reshape(x.shape))
        Em, gm = sheet.energy(x - d.reshape(x.shape))
        assert g.ravel()[i] == pytest.approx((Ep - Em) / (2 * h), rel=1e-5, abs=1e-7)
        np.testing.assert_allclose(H[:, i], (gp - gm).ravel() / (2 * h), rtol=1e-4, atol=1e-3)
    Hp = sheet.hessian(x, project=True).toarray()
    assert np.min(np.linalg.eigvalsh(Hp)) > -1e-6  # projected: positive semi-definite


def test_equilibrium_balances_forces_and_sags():
    mesh = ClothMesh.build()
    sheet = StaticSheet(mesh, 1574.0)
    x = sheet.solve(flat_patch_positions(mesh, np.eye(4)))
    _, g = sheet.energy(x)
    assert np.max(np.abs(g[sheet.free])) < 1e-9  # spring forces balance the weight at every free node
    assert 0.03 < -x[:, 2].min() < 0.04  # as the soft body at 1/240 s: 3.5 cm
