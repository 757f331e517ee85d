"""Fault injection into the co-transport run: the robot's commands go to zero in time, nothing crashes, no
limit is crossed, the robot follows again afterwards, and the summary and recording are complete.
Everything judged is read back from the run's recording (the sim's joint states, the commands sent)."""
import domain_coordinator
import pytest

from bow_cloth_bringup.fault_suite import run_suite
from bow_cloth_bringup.faults import FAULTS

pytestmark = pytest.mark.slow

CI_FAULTS = ["joint_states_freeze", "state_delay", "nan_hands", "absurd_hands", "malformed_arm_command",
             "malformed_joint_states", "wrong_encoding", "flood_arm_command", "kill_wholebody_qp",
             "kill_task_controller", "out_of_reach"]


@pytest.mark.parametrize("name", CI_FAULTS)
def test_fault(name, tmp_path, monkeypatch):
    with domain_coordinator.domain_id() as domain:
        monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
        (row,) = run_suite(str(tmp_path), doc=None, names=[name])
    spec = FAULTS[name]
    assert row["summary_complete"] and row["recording_complete"], row
    assert not row["crashed"], row
    assert not row["limits_crossed"], row
    assert row["stopped_safely"], row
    if spec.expect_stop:
        assert row["safe_in_time"], row
    if spec.counted_by:  # every bad message is rejected and counted in the node's status
        assert row["rejections_counted"] > 0, row
    if spec.kind != "path":
        assert row["recovered"], row
    else:
        assert row["recovered"] is None


def test_unknown_or_impossible_faults_are_refused():
    from bow_cloth_bringup.cotransport import RunConfig

    with pytest.raises(ValueError, match="unknown fault"):
        RunConfig(fault="gremlins")
    with pytest.raises(ValueError, match="needs --processes"):
        RunConfig(fault="kill_wholebody_qp")
