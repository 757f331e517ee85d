"""The start transient on the sheet alone (``bow_cloth_planner.start_transient``): where it ends against the
planner's own equilibria, how its peak orders with the move's speed, and its input checks. The run that starts
this way is compared with it in ``tests/test_cotransport.py``."""
import numpy as np
import pytest

from bow_cloth_control.resources import pose_table_path
from bow_cloth_planner.optimal_pose import RobotPose, SheetEvaluator
from bow_cloth_planner.start_transient import first_order, hold, ramp, simulate, start_distance
from bow_cloth_planner.table import PoseTable
from bow_sim_bridge.cloth import ClothSpec


@pytest.fixture(scope="module")
def table():
    return PoseTable.load(pose_table_path())


def test_an_approach_ends_at_the_tables_optimum(table):
    # the table's V* came from the planner's optimisation (its own moves, settling and averaging)
    tr = simulate(table, first_order(3.0))
    assert tr.diverged is None
    assert tr.final == pytest.approx(table.optimum_V(ClothSpec().edge_held, 0.0), rel=0.02)
    assert tr.settling_time is not None and tr.settling_time < 1.0


def test_a_held_sheet_ends_where_the_planners_evaluator_settles_it(table):
    spec = ClothSpec()
    held = simulate(table, hold(), duration=4.0)
    at_start = SheetEvaluator(spec).evaluate(spec.edge_held, 0.0, RobotPose(spec.span, 0.0, spec.edge_held))
    assert held.final == pytest.approx(at_start, rel=0.02)
    assert held.final > 1.5 * held.V_star  # the flat start's edge is far from the optimum


def test_faster_moves_into_the_pose_peak_higher(table):
    peaks = [simulate(table, ramp(d), duration=1.0).peak[0] for d in (0.0, 0.05, 0.1, 0.2, 0.3)]
    assert all(a > b for a, b in zip(peaks, peaks[1:])), peaks
    assert start_distance(table) == pytest.approx(0.317, abs=0.005)  # the grippers' way from the flat start


def test_before_its_delay_a_start_is_the_held_one(table):
    late = simulate(table, first_order(3.0), delay=0.2, duration=0.5)
    held = simulate(table, hold(), duration=0.5)
    before = late.t < 0.2 - 1e-9
    assert np.array_equal(late.V[before], held.V[before])
    assert not np.allclose(late.V[~before], held.V[~before])


@pytest.mark.parametrize("delay,duration", [(-0.1, 1.0), (0.0, 0.0), (float("nan"), 1.0), (0.0, float("inf"))])
def test_bad_timings_are_refused(table, delay, duration):
    with pytest.raises(ValueError, match="delay must be"):
        simulate(table, hold(), delay, duration)
