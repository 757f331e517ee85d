"""The sheet's marker, serialized from its arrays, against rclpy's own serialization of the same message."""
import numpy as np
import pytest
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from bow_sim_bridge.cloth import ClothMesh, ClothSpec
from bow_sim_bridge.markers import cloth_markers, cost_colours


def _reference(mesh, positions, cost, stamp, frame_id, stride) -> MarkerArray:
    """The same marker built as rclpy objects, its triangles from the grid cell by cell."""
    g = mesh.grid[::stride, ::stride]
    rows, cols = g.shape
    first, second = [], []
    for i in range(rows - 1):
        for j in range(cols - 1):
            first.append((g[i, j], g[i, j + 1], g[i + 1, j + 1]))
            second.append((g[i, j], g[i + 1, j + 1], g[i + 1, j]))
    corners = [k for tri in first + second for k in tri]
    colours = cost_colours(cost)
    m = Marker()
    m.header.stamp, m.header.frame_id = stamp, frame_id
    m.ns, m.id, m.type, m.action = "cloth", 0, Marker.TRIANGLE_LIST, Marker.ADD
    m.pose.orientation.w = 1.0
    m.scale.x = m.scale.y = m.scale.z = 1.0
    m.color.r = m.color.g = m.color.b = m.color.a = 1.0
    m.points = [Point(x=float(positions[k, 0]), y=float(positions[k, 1]), z=float(positions[k, 2])) for k in corners]
    m.colors = [ColorRGBA(r=float(colours[k, 0]), g=float(colours[k, 1]), b=float(colours[k, 2]), a=1.0)
                for k in corners]
    return MarkerArray(markers=[m])


@pytest.mark.parametrize("spec,stride,frame", [(ClothSpec(), 2, "odom"), (ClothSpec(nu=7, nv=5), 1, "o"),
                                               (ClothSpec(nu=9, nv=9), 2, "a_frame")])
def test_the_serialized_marker_is_rclpy_s_serialization_of_the_same_message(spec, stride, frame):
    """Field for field and the same length (so the same layout; rclpy leaves its padding bytes uninitialised),
    for frame names that leave what follows them at different alignments, and unequal grids."""
    mesh = ClothMesh.build(spec)
    rng = np.random.default_rng(len(frame))
    positions = mesh.rest + rng.normal(scale=0.01, size=mesh.rest.shape)
    cost = rng.uniform(0.0, 2e-4, len(mesh.rest))
    stamp = Time(sec=1234, nanosec=567890123)
    ours = cloth_markers(mesh, positions, cost, stamp, frame, stride)
    theirs = serialize_message(_reference(mesh, positions, cost, stamp, frame, stride))
    assert len(ours) == len(theirs)
    back = deserialize_message(ours, MarkerArray)
    assert back == deserialize_message(theirs, MarkerArray)  # (the colours as float32 both ways)
    assert len(back.markers[0].points) == 6 * (len(mesh.grid[::stride, 0]) - 1) * (len(mesh.grid[0, ::stride]) - 1)
