"""The main job end to end: the whole graph carries the sheet with the simulated person (short runs).

One camera run in this process is the reference; a run with ground-truth perception, one at another
real-time factor and one with every node in its own process (``ros2 run``-style, over loopback DDS)
must give the same metrics within tolerance. Everything asserted comes from the sim's ground truth or
from an independent recomputation, not from the controllers' own reports.
"""
import json
import os
import signal
import subprocess
import sys

import domain_coordinator
import numpy as np
import pytest

from bow_cloth_bringup.cotransport import RunConfig, run
from bow_cloth_bringup.metrics import trace_from_recording
from bow_cloth_bringup.pacing import PACED_RTF
from bow_cloth_bringup.recording import RecordingError, check_recording
from bow_cloth_control.resources import config_dir
from bow_cloth_planner.table import PoseTable
from bow_sim_bridge.cloth import ClothSpec

pytestmark = pytest.mark.slow

# paced as the main job is, below what the graph sustains here: free-running, sim time is made by the physics
# thread while the one-process executor waits for the GIL, and run-to-run differences measured the scheduler
# (one camera run, seen once, ended 3.4 cm from its ground-truth twin, against the usual 1-3 mm)
SHORT = dict(path="backwards_turn", start_delay=2.0, duration=3.0, tail=0.5, quiet=True, keyframes=(1.0,),
             real_time_factor=PACED_RTF)


def _run(tmp_path_factory, name, **kw):
    with domain_coordinator.domain_id() as domain:
        out = tmp_path_factory.mktemp(name)
        return run(RunConfig(out=str(out), domain_id=domain, **{**SHORT, **kw})), out


@pytest.fixture(scope="module")
def camera_run(tmp_path_factory):
    return _run(tmp_path_factory, "camera")


@pytest.fixture(scope="module")
def ground_truth_run(tmp_path_factory):
    return _run(tmp_path_factory, "ground_truth", perception="ground_truth")


def _final_base(out):
    trace, _, _ = trace_from_recording(out / "recording.mcap")
    return trace.arrays()["odom"][-1, 1:4]


def test_short_run_follows_the_person_and_holds_the_sheet(camera_run):
    s, out = camera_run
    assert s["completed"] and s["stopped_safely"], s["reason"]
    assert s["sheet_held"]
    assert s["qp_failures"] == 0
    assert s["joint_limit_margin_min_rad"] > 0.0
    # against the table's optimum for the person's true hands (whole runs: V/V* max 1.4-2.1); a sheet pulled
    # apart has V of several m^2, tens of times the optimum's 0.14
    assert s["strain"]["ratio_to_optimum_max"] < 3.0
    assert s["strain"]["ratio_to_optimum_mean"] < 2.0
    assert s["hand_error_m_rms"] < 0.02
    assert s["tracking_error"]["position_m"]["mean"] < 0.05
    trace, keyframes, first_person = trace_from_recording(out / "recording.mcap")
    a = trace.arrays()
    # the robot followed: the base moved as far as the person did (backing up at 0.25 m/s for 3 s), plus the
    # closing from the flat start (the sheet's span apart) to the table's optimal distance for the person's grip
    person = a["gt_person"]
    walked = np.hypot(*(person[-1, 1:3] - person[0, 1:3]))
    moved = np.hypot(*(a["odom"][-1, 1:3] - a["odom"][0, 1:3]))
    optimum, _ = PoseTable.load(config_dir() / "pose_lookup.json").lookup(ClothSpec().edge_held, 0.0)
    assert walked == pytest.approx(0.75, abs=0.02)
    assert moved == pytest.approx(walked + ClothSpec().span - optimum.d_x, abs=0.1)
    # the robot is at rest after the controllers stopped, by the sim's own joint states
    assert np.all(a["joints"][-1, 15:] == 0.0) and np.all(a["odom"][-1, 4:] == 0.0)
    for name in ("summary.json", "strain.png", "paths.png", "keyframe_01.0s.png", "recording.mcap"):
        assert (out / name).stat().st_size > 0, name
    assert json.loads((out / "summary.json").read_text())["path"] == "backwards_turn"
    for key in ("path", "completed", "stopped_safely", "reason", "sim_time_s", "wall_time_s", "real_time_factor",
                "strain", "tracking_error", "hand_error_m_rms", "joint_limit_margin_min_rad", "qp_failures", "phases"):
        assert key in s
    assert [p["name"] for p in s["phases"]][:2] == ["settle", "back up"]


def test_recording_is_complete_and_a_truncated_one_is_reported(camera_run, tmp_path):
    s, out = camera_run
    info = check_recording(out / "recording.mcap")
    assert info.topics["/clock"] > 0 and info.topics["/joint_states"] > 0 and info.topics["/cmd_vel"] > 0
    assert info.topics["/head_camera/color/image_raw"] > 0
    data = (out / "recording.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(RecordingError):
        check_recording(cut)


def test_ground_truth_perception_gives_the_same_control_metrics(camera_run, ground_truth_run):
    cam, gt = camera_run[0], ground_truth_run[0]
    assert gt["completed"] and gt["stopped_safely"]
    assert gt["hand_error_m_rms"] == pytest.approx(0.0, abs=1e-9)  # the ground truth is the truth
    te_cam, te_gt = cam["tracking_error"], gt["tracking_error"]
    # with ground truth the received desired frame is the true one (up to its sampling lag)
    assert te_gt["received_frame_position_m"]["mean"] < 0.015
    # control quality on what each controller was given is the same ...
    assert abs(te_cam["position_m_vs_received"]["mean"] - te_gt["position_m_vs_received"]["mean"]) < 0.015
    # ... and against the truth the camera run may be worse only by what perception put into its target
    perception = te_cam["received_frame_position_m"]["mean"]
    assert te_cam["position_m"]["mean"] - te_gt["position_m"]["mean"] < 0.015 + perception
    assert np.linalg.norm(_final_base(camera_run[1])[:2] - _final_base(ground_truth_run[1])[:2]) < 0.03


def test_results_do_not_depend_on_the_real_time_factor(ground_truth_run, tmp_path_factory):
    slow, out = _run(tmp_path_factory, "slow", perception="ground_truth", real_time_factor=0.1)
    fast = ground_truth_run[0]
    assert slow["real_time_factor"] < 0.12 and fast["real_time_factor"] > 1.5 * slow["real_time_factor"]
    assert np.linalg.norm(_final_base(out)[:2] - _final_base(ground_truth_run[1])[:2]) < 0.02
    assert slow["strain"]["mean"] == pytest.approx(fast["strain"]["mean"], rel=0.3)
    assert slow["tracking_error"]["position_m"]["mean"] == pytest.approx(
        fast["tracking_error"]["position_m"]["mean"], abs=0.01)


def test_separate_processes_give_the_same_run(ground_truth_run, tmp_path_factory):
    procs, out = _run(tmp_path_factory, "processes", perception="ground_truth", processes=True)
    assert procs["completed"] and procs["stopped_safely"], procs["reason"]
    assert procs["mode"] == "processes"
    assert set(procs["cpu_share"]) >= {"fake_bow", "ground_truth_hands", "pose_lookup", "task_controller",
                                       "wholebody_qp"}
    assert np.linalg.norm(_final_base(out)[:2] - _final_base(ground_truth_run[1])[:2]) < 0.03
    assert procs["tracking_error"]["position_m"]["mean"] == pytest.approx(
        ground_truth_run[0]["tracking_error"]["position_m"]["mean"], abs=0.015)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupted_run_still_writes_its_summary_and_a_complete_recording(tmp_path, sig):
    """The main job as a user starts it; a signal mid-run ends it like any other ending."""
    with domain_coordinator.domain_id() as domain:
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
        proc = subprocess.Popen([sys.executable, "-m", "bow_cloth_bringup.cli", "run", "--perception", "ground_truth",
                                 "--out", str(tmp_path)], env=env, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True)
        lines = []
        for line in proc.stdout:  # wait until the run is under way
            lines.append(line)
            if line.startswith("t =   2."):
                break
        proc.send_signal(sig)
        out = proc.communicate(timeout=120)[0]
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert f"interrupted by {signal.Signals(sig).name}" in summary["reason"], "".join(lines) + out
    assert not summary["completed"] and summary["stopped_safely"]
    assert summary["recording"]["complete"]
    assert check_recording(tmp_path / "recording.mcap").topics["/joint_states"] > 100


def test_the_result_line_of_a_run_whose_sim_never_started():
    """A run that never got sim time has no strain: its last line says so instead of failing to print."""
    from bow_cloth_bringup.cotransport import result_line

    summary = {"completed": False, "reason": "sim time stopped advancing at 0.00 s", "sim_time_s": 0.0,
               "wall_time_s": 130.5, "real_time_factor": 0.0,
               "strain": {"mean": None, "max": None, "ratio_to_optimum_mean": None, "ratio_to_optimum_max": None}}
    line = result_line("backwards_turn", summary, "/tmp/x")
    assert "NOT completed (sim time stopped advancing" in line and "V mean n/a max n/a (xn/a / xn/a" in line
    summary["strain"] = {"mean": 1e-4, "max": 3e-4, "ratio_to_optimum_mean": 1.5, "ratio_to_optimum_max": 4.0}
    assert "V mean 0.0001 max 0.0003 (x1.50 / x4.00 of the optimum)" in result_line("p", summary, "/tmp/x")
