"""The chair-to-person gap: the footprint read from a URDF, the gap against a brute-force distance to the
rectangle's outline, and the run's least gap against its series."""
import math

import numpy as np
import pytest

from bow_cloth_bringup.clearance import Footprint, arm_clearance, base_footprint, person_clearance
from bow_cloth_bringup.metrics import arms_closest_to_person, closest_to_person
from bow_cloth_control.kinematics import BowKinematics
from bow_sim_bridge.fake_bow_node import CARRY_ARMS
from bow_sim_bridge.person import TORSO_RADIUS

URDF = """<robot name="r">
  <link name="base_link"/>
  <link name="chair"><collision><origin xyz="0.05 -0.02 0.1"/><geometry><box size="0.4 0.6 0.2"/></geometry>
  </collision></link>
  <joint name="chair_joint" type="fixed"><parent link="base_link"/><child link="chair"/>
    <origin xyz="0.1 0 0.14" rpy="0 0 1.5707963267948966"/></joint>
  <link name="wheel"><collision><origin rpy="1.5707963267948966 0 0"/>
    <geometry><cylinder radius="0.1" length="0.05"/></geometry></collision></link>
  <joint name="wheel_joint" type="fixed"><parent link="chair"/><child link="wheel"/><origin xyz="0 0.5 0"/></joint>
  <link name="arm"><collision><geometry><box size="3 3 3"/></geometry></collision></link>
  <joint name="arm_joint" type="revolute"><parent link="chair"/><child link="arm"/><axis xyz="0 0 1"/></joint>
</robot>"""


def test_the_footprint_holds_every_shape_fixed_to_base_link_turned_as_the_urdf_turns_it(tmp_path):
    """The chair turned 90 deg on base_link (its box's x along base_link's y), a wheel on it with its cylinder's
    axis along the chair's y; the arm's box on a revolute joint is left out."""
    f = tmp_path / "r.urdf"
    f.write_text(URDF)
    fp = base_footprint(f)
    # chair: centre (0.1 + 0.02, 0.05), half (0.3, 0.2); wheel: centre (0.1 - 0.5, 0), half (0.025, 0.1)
    assert (fp.x_lo, fp.x_hi, fp.y_lo, fp.y_hi) == pytest.approx((-0.425, 0.42, -0.15, 0.25))
    shipped = base_footprint()  # the chair's box, its wheels (r 0.145) and casters, Baxter's torso
    assert shipped.x_lo < -0.225 and shipped.x_hi > 0.225 and shipped.y_hi >= 0.275 + 0.025


def test_a_urdf_without_a_base_shape_or_with_a_mesh_is_refused(tmp_path):
    f = tmp_path / "r.urdf"
    f.write_text('<robot name="r"><link name="base_link"/></robot>')
    with pytest.raises(ValueError, match="no collision shape"):
        base_footprint(f)
    f.write_text('<robot name="r"><link name="base_link"><collision><geometry><mesh filename="a.stl"/></geometry>'
                 '</collision></link></robot>')
    with pytest.raises(ValueError, match="without a box"):
        base_footprint(f)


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
    """The base drives along x at 0.1 m/s while the person walks across its path on a coarser grid of their own
    (the metric interpolates their pose to the base's stamps); only the stamps both series cover count."""
    t = np.linspace(0.0, 10.0, 1001)
    odom = np.column_stack([t, 0.1 * t, np.zeros_like(t), np.zeros_like(t), np.zeros((len(t), 2))])
    tp = np.linspace(0.0, 9.0, 37)  # the person's stamps: every 0.25 s, ending before the odometry does
    person = np.column_stack([tp, np.full_like(tp, 2.0), 1.8 - 0.4 * tp, np.zeros_like(tp)])
    fp = base_footprint()
    got = closest_to_person(odom, person)
    ok = t <= 9.0
    gap = [_brute_gap((0.1 * ti, 0.0, 0.0), np.array([2.0, 1.8 - 0.4 * ti]), fp, TORSO_RADIUS) for ti in t[ok]]
    k = int(np.argmin(gap))
    assert got["person_clearance_min_m"] == pytest.approx(gap[k], abs=1e-3)
    assert got["person_clearance_min_at_s"] == pytest.approx(t[ok][k], abs=0.02)
    assert closest_to_person(odom, np.zeros((0, 4))) == {"person_clearance_min_m": None,
                                                         "person_clearance_min_at_s": None}


def test_the_arms_gap_is_the_least_distance_of_their_segments_to_the_axis():
    rng = np.random.default_rng(5)
    for _ in range(50):
        P = rng.uniform(-1, 1, (2, 4, 3))
        centre = rng.uniform(-1, 1, 2)
        s = np.linspace(0.0, 1.0, 2001)[:, None]
        dense = np.concatenate([P[a, i, :2] + s * (P[a, i + 1, :2] - P[a, i, :2]) for a in range(2) for i in range(3)])
        want = float(np.min(np.linalg.norm(dense - centre, axis=1))) - 0.17
        assert arm_clearance(P, centre, 0.17) == pytest.approx(want, abs=2e-3)


def test_the_run_s_arms_gap_pairs_each_joint_state_with_the_base_at_its_own_stamp():
    """The odometry on a coarser grid with a hole (a frozen topic): the base is interpolated to each joint state's
    stamp, not paired by index; the base drives straight at a standing person, so the interpolation is exact."""
    kin = BowKinematics()
    t = np.linspace(0.0, 4.0, 401)
    joints = np.column_stack([t, np.tile(CARRY_ARMS, (len(t), 1))])
    to = np.concatenate([np.arange(0.0, 1.5, 0.02), np.arange(2.5, 4.01, 0.02)])  # no odometry 1.5-2.5 s
    odom = np.column_stack([to, 0.2 * to, np.zeros_like(to), np.zeros_like(to)])
    person = np.array([[0.0, 2.0, 0.0, math.pi], [4.0, 2.0, 0.0, math.pi]])
    got = arms_closest_to_person(joints, odom, person, kin)
    end = min(to[-1], 4.0)
    want = arm_clearance(kin.arm_skeletons_stacked(np.array(CARRY_ARMS), (0.2 * end, 0.0, 0.0))[0],
                         np.array([2.0, 0.0]), TORSO_RADIUS)
    assert got["person_arm_clearance_min_m"] == pytest.approx(want, abs=1e-9)
    assert got["person_arm_clearance_min_at_s"] == pytest.approx(t[t <= to[-1]][-1])
