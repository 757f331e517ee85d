"""The chair-to-person gap: the footprint read from a URDF, the gap against a brute-force distance to the
rectangle's outline, and the run's least gap against its series."""
import math

import numpy as np
import pytest

from bow_cloth_bringup.clearance import Footprint, chair_footprint, person_clearance
from bow_cloth_bringup.metrics import closest_to_person
from bow_sim_bridge.person import TORSO_RADIUS

URDF = """<robot name="r">
  <link name="base_link"/>
  <link name="chair"><collision><origin xyz="0.05 -0.02 0.1"/><geometry><box size="0.4 0.6 0.2"/></geometry>
  </collision></link>
  <joint name="chair_joint" type="fixed"><parent link="base_link"/><child link="chair"/><origin xyz="0.1 0 0.14"/>
  </joint>
</robot>"""


def test_the_footprint_is_the_chair_box_placed_on_base_link(tmp_path):
    f = tmp_path / "r.urdf"
    f.write_text(URDF)
    fp = chair_footprint(f)
    assert (fp.x_lo, fp.x_hi, fp.y_lo, fp.y_hi) == pytest.approx((-0.05, 0.35, -0.32, 0.28))
    shipped = chair_footprint()
    assert shipped.x_lo < 0.0 < shipped.x_hi and shipped.y_lo < 0.0 < shipped.y_hi


def test_a_urdf_without_a_chair_box_is_refused(tmp_path):
    f = tmp_path / "r.urdf"
    f.write_text('<robot name="r"><link name="base_link"/></robot>')
    with pytest.raises(ValueError, match="chair"):
        chair_footprint(f)


def _brute_gap(base, point, fp, radius):
    """The distance from the point to a dense outline of the rectangle (negative inside), less the radius."""
    s = np.linspace(0.0, 1.0, 4001)
    xs, ys = fp.x_lo + s * (fp.x_hi - fp.x_lo), fp.y_lo + s * (fp.y_hi - fp.y_lo)
    outline = np.concatenate([np.stack([xs, np.full_like(s, fp.y_lo)], 1), np.stack([xs, np.full_like(s, fp.y_hi)], 1),
                              np.stack([np.full_like(s, fp.x_lo), ys], 1), np.stack([np.full_like(s, fp.x_hi), ys], 1)])
    c, sn = math.cos(base[2]), math.sin(base[2])
    world = np.stack([base[0] + c * outline[:, 0] - sn * outline[:, 1],
                      base[1] + sn * outline[:, 0] + c * outline[:, 1]], 1)
    d = float(np.min(np.linalg.norm(world - point, axis=1)))
    lx = c * (point[0] - base[0]) + sn * (point[1] - base[1])
    ly = -sn * (point[0] - base[0]) + c * (point[1] - base[1])
    inside = fp.x_lo < lx < fp.x_hi and fp.y_lo < ly < fp.y_hi
    return (-d if inside else d) - radius


def test_the_gap_is_the_distance_to_the_footprint_less_the_radius():
    rng = np.random.default_rng(3)
    fp = Footprint(-0.3, 0.25, -0.2, 0.28)
    bases = np.column_stack([rng.uniform(-1, 1, 200), rng.uniform(-1, 1, 200), rng.uniform(-4, 4, 200)])
    points = bases[:, :2] + rng.uniform(-0.8, 0.8, (200, 2))
    got = person_clearance(bases, points, fp, 0.17)
    want = [_brute_gap(b, p, fp, 0.17) for b, p in zip(bases, points)]
    assert got == pytest.approx(want, abs=1e-3)  # the outline's sampling: 0.55 m / 4000
    assert np.any(got < 0) and np.any(got > 0)


def test_the_run_s_least_gap_and_when():
    t = np.linspace(0.0, 10.0, 101)
    odom = np.column_stack([t, 0.1 * t, np.zeros_like(t), np.zeros_like(t), np.zeros((len(t), 2))])
    person = np.array([[0.0, 2.0, 0.0, math.pi], [10.0, 2.0, 0.0, math.pi]])
    fp = chair_footprint()
    got = closest_to_person(odom, person)
    assert got["person_clearance_min_m"] == pytest.approx(2.0 - 1.0 - fp.x_hi - TORSO_RADIUS)
    assert got["person_clearance_min_at_s"] == pytest.approx(10.0)
    assert closest_to_person(odom, np.zeros((0, 4))) == {"person_clearance_min_m": None,
                                                         "person_clearance_min_at_s": None}
