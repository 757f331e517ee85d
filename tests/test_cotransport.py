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
import time
from xml.etree import ElementTree

import domain_coordinator
import numpy as np
import pytest
from mcap.reader import make_reader
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from bow_cloth_bringup.cotransport import RunConfig, run
from bow_cloth_bringup.metrics import trace_from_recording
from bow_cloth_bringup.recording import RecordingError, check_recording
from bow_cloth_bringup.transient_report import task_gain
from bow_cloth_bringup.wakeup_probe import PRIORITY
from bow_cloth_control import interface as bow
from bow_cloth_control import ros_io
from bow_cloth_control.resources import config_dir, urdf_path
from bow_cloth_planner.start_transient import first_order, hold, simulate
from bow_cloth_planner.table import PoseTable
from bow_sim_bridge.cloth import ClothSpec

pytestmark = pytest.mark.slow

# paced as the main job is, below what the graph sustains here: free-running, sim time is made by the physics
# thread while the one-process executor waits for the GIL, and run-to-run differences measured the scheduler
# (one camera run, seen once, ended 3.4 cm from its ground-truth twin, against the usual 1-3 mm)
# V/V* while the person walks: measured 1.06 mean, 1.09-1.12 max with either perception
STRAIN_MEAN, STRAIN_MAX = 1.2, 1.3
# as the main job runs: as fast as the graph allows, the simulation waiting for the controllers (lock-step)
SLOW_RTF = 0.2  # the paced run of the real-time-factor comparison
SHORT = dict(path="backwards_turn", start_delay=2.0, duration=3.0, tail=0.5, quiet=True, keyframes=(1.0,))


# the tests sharing the module's runs on one xdist worker, so that each run is made once
SHARED_RUNS = pytest.mark.xdist_group("cotransport_runs")
# the runs on the wall clock one after the other: beside each other they share the two cores (a real-time run took
# 17.0 s of wall time for 5.5 s beside the rehearsal's twelve processes)
WALL_CLOCK = pytest.mark.xdist_group("wall_clock")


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


def _phase(summary: dict, name: str) -> dict:
    (phase,) = [p for p in summary["phases"] if p["name"] == name]
    return phase


def _arm_commands(out, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray]:
    """(arrival times [s], commands (n, 14) [rad/s]) of the arm commands the recording holds in [t0, t1)."""
    times, rows = [], []
    with open(out / "recording.mcap", "rb") as f:
        for _, _, m in make_reader(f).iter_messages(topics=[bow.ARM_VELOCITY_COMMAND.name], log_time_order=True):
            t = m.log_time * 1e-9
            if t0 <= t < t1:
                times.append(t)
                rows.append(deserialize_message(m.data, Float64MultiArray).data)
    return np.array(times), np.array(rows, dtype=float).reshape(-1, bow.N_ARM_JOINTS)


def _urdf_velocity_limits() -> np.ndarray:
    """The arm joints' velocity limits [rad/s] (14,), ARM_JOINTS order, read from the URDF's own text."""
    joints = {j.get("name"): j for j in ElementTree.parse(urdf_path()).getroot().iter("joint")}
    return np.array([float(joints[n].find("limit").get("velocity")) for n in bow.ARM_JOINTS])


def _assert_the_qp_kept_commanding(out, t0: float, t1: float) -> None:
    """Read from the recording, not from the QP's report: while the person walked, arm commands kept arriving,
    each finite, within the URDF's velocity limits and not the all-zero stop that a failed solve sends.

    The QP ticks at 100 Hz of sim time (measured 100 Hz on an idle machine); with every node on one executor on
    a loaded machine its timer fired at ~69 Hz with gaps up to 0.063 s, so the bound is 60 Hz and half the
    0.2-s arm command timeout."""
    t, u = _arm_commands(out, t0, t1)
    assert len(t) >= 0.6 * 100 * (t1 - t0), len(t)
    assert np.max(np.diff(t)) < 0.1, np.max(np.diff(t))
    assert np.all(np.isfinite(u)) and np.all(np.abs(u) <= _urdf_velocity_limits() + 1e-9)
    assert np.all(np.any(u != 0.0, axis=1)), f"{np.sum(~np.any(u != 0.0, axis=1))} all-zero commands"


@SHARED_RUNS
def test_short_run_follows_the_person_and_holds_the_sheet(camera_run):
    s, out = camera_run
    assert s["completed"] and s["stopped_safely"], s["reason"]
    assert s["sheet_held"]
    assert s["joint_limit_margin_min_rad"] > 0.0
    _assert_the_qp_kept_commanding(out, SHORT["start_delay"], SHORT["start_delay"] + SHORT["duration"])
    # against the table's optimum for the person's true hands: while walking V stays within STRAIN_MEAN /
    # STRAIN_MAX of it (a sheet pulled apart has V of several m^2, tens of times the optimum's 0.14)
    walk = _phase(s, "back up")
    assert walk["strain"]["ratio_to_optimum_mean"] < STRAIN_MEAN
    assert walk["strain"]["ratio_to_optimum_max"] < STRAIN_MAX
    assert s["hand_error_m_rms"] < 0.02  # measured 2.5-10 mm
    assert walk["tracking_error"]["position_m"]["mean"] < 0.03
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
    assert s["machine_wakeup"] is None  # the probe beside the loops runs on the wall clock only
    assert s["control_deadline_misses_by_cause"] is None  # so do the loops' thread measurements


@SHARED_RUNS
def test_the_start_spike_is_the_sheets_own_for_when_the_arms_moved(camera_run):
    # the whole graph's start (the sim's V) against the sheet alone with the grippers moving in at K_t from the
    # run's first arm motion: the recorded peak where the model puts it (measured 0.184 at 0.383 s against 0.1835
    # at 0.375 s); a sheet left to fall before the grippers move peaks far higher
    s, _ = camera_run
    tr = s["initial_transient"]
    table = PoseTable.load(config_dir() / "pose_lookup.json")
    model = simulate(table, first_order(task_gain()), delay=tr["arms_first_move_s"])
    peak, at = model.peak
    assert 0.1 < tr["arms_first_move_s"] < 0.5  # the first image, its hands, the lookup
    assert tr["peak_V"] == pytest.approx(peak, rel=0.08)
    assert tr["peak_at_s"] == pytest.approx(at, abs=0.05)
    assert simulate(table, hold()).peak[0] > 1.4 * tr["peak_V"]


@SHARED_RUNS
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


@SHARED_RUNS
def test_ground_truth_perception_gives_the_same_control_metrics(camera_run, ground_truth_run):
    cam, gt = camera_run[0], ground_truth_run[0]
    assert gt["completed"] and gt["stopped_safely"]
    assert gt["hand_error_m_rms"] == pytest.approx(0.0, abs=1e-9)  # the ground truth is the truth
    te_cam, te_gt = cam["tracking_error"], gt["tracking_error"]
    # with ground truth the received desired frame is the true one (up to its sampling lag)
    assert te_gt["received_frame_position_m"]["mean"] < 0.015
    # control quality on what each controller was given is the same ...
    assert abs(te_cam["position_m_vs_received"]["mean"] - te_gt["position_m_vs_received"]["mean"]) < 0.015
    # ... and so is what they achieved against the truth while the person walked
    assert _phase(cam, "back up")["tracking_error"]["position_m"]["mean"] == pytest.approx(
        _phase(gt, "back up")["tracking_error"]["position_m"]["mean"], abs=0.008)
    assert _phase(cam, "back up")["strain"]["ratio_to_optimum_mean"] == pytest.approx(
        _phase(gt, "back up")["strain"]["ratio_to_optimum_mean"], abs=0.05)
    assert np.linalg.norm(_final_base(camera_run[1])[:2] - _final_base(ground_truth_run[1])[:2]) < 0.03


@SHARED_RUNS
def test_results_do_not_depend_on_the_real_time_factor(camera_run, tmp_path_factory):
    """The camera's path too: each frame goes out its latency after its exposure and the simulation waits for
    the perception chain's answer (free-running, the image -> command latency was 42-50 ms here against 8 ms at a
    fifth of real time, and the tracking error 1.9 mm apart)."""
    # a fifth of real time: well below what the one-process graph makes unpaced (~0.5-1 here, ~0.5 beside a test)
    slow, out = _run(tmp_path_factory, "slow", real_time_factor=SLOW_RTF)
    fast = camera_run[0]
    # paced as asked, or as fast as it goes; lock-stepped either way (no pace is demanded of the machine)
    assert slow["real_time_factor_requested"] == SLOW_RTF and fast["real_time_factor_requested"] is None
    assert slow["lock_step"] and fast["lock_step"] and slow["clock"] == fast["clock"] == "sim"
    assert 0.8 * SLOW_RTF < slow["real_time_factor"] < 1.1 * SLOW_RTF  # paced, not merely slow
    # while the clock ran the pace is the one asked for; the whole run's figure has the start-up in it as well
    running = slow["running"]
    assert running["real_time_factor"] == pytest.approx(SLOW_RTF, rel=0.06), running
    assert running["startup_wall_s"] > 0.5 and running["sim_time_s"] <= slow["sim_time_s"]
    assert running["wall_time_s"] + running["startup_wall_s"] < slow["wall_time_s"]
    assert running["cpu_core_s_per_sim_s"] > 0 and set(running["cpu_share"]) <= set(slow["cpu_share"]) | {
        "this_process_children"}
    # where the lock-step gave up waiting (a loaded machine), the runs may part: said with every comparison
    waits = [{k: s["node_status"]["fake_bow: fake BOW"]["values"].get(k) for k in
              ("perception_timeouts", "base_late", "camera_late", "lock_step_timeouts")} for s in (slow, fast)]
    for key in ("image_to_desired_frame_median", "image_to_base_command_median"):
        assert slow["latency_s"][key] == pytest.approx(fast["latency_s"][key], abs=1e-6), (key, waits)
    assert np.linalg.norm(_final_base(out)[:2] - _final_base(camera_run[1])[:2]) < 0.01, waits
    assert _phase(slow, "back up")["strain"]["ratio_to_optimum_mean"] == pytest.approx(
        _phase(fast, "back up")["strain"]["ratio_to_optimum_mean"], abs=0.005), waits
    # measured 0.4 mm apart (the ground-truth path's own residual: 0.2 mm)
    assert slow["tracking_error"]["position_m"]["mean"] == pytest.approx(
        fast["tracking_error"]["position_m"]["mean"], abs=1.5e-3), waits


def _fifo_allowed(priority: int = 1) -> bool:
    child = subprocess.Popen(["sleep", "5"])
    try:
        os.sched_setscheduler(child.pid, os.SCHED_FIFO, os.sched_param(priority))
        return True
    except PermissionError:
        return False
    finally:
        child.kill()
        child.wait()


@WALL_CLOCK
def test_a_real_time_run_is_on_the_wall_clock(tmp_path_factory):
    """As against the robot: no /clock in the recording, every stamp the wall clock's, the run's figures on the
    time since the fake BOW's clock origin, and the control loops' deadlines counted."""
    wall0 = time.time()
    # every node its own process, as on the robot (one process cannot hold real time here: its one executor fell
    # a second behind the recording's own joint states)
    rt, out = _run(tmp_path_factory, "real_time", perception="ground_truth", real_time=True, processes=True)
    assert rt["stopped_safely"], rt["reason"]
    if rt["sim_overruns"] == 0:  # the machine kept real time (on 2 cores under load it may not: then the controllers'
        assert rt["completed"], rt["reason"]  # state is late and they hold, which the rest of this test still shows)
    assert rt["clock"] == "wall" and not rt["lock_step"] and isinstance(rt["sim_overruns"], int)
    # the simulated robot's loop and the control loops ran at SCHED_FIFO, wherever this machine allows it
    assert rt["realtime_priority"] is _fifo_allowed()
    assert isinstance(rt["control_deadline_misses"], int) and rt["control_worst_lateness_ms"] >= 0.0
    assert sum(rt["control_deadline_misses_by_cause"].values()) == rt["control_deadline_misses"]
    # the machine's own wake-ups beside them, from the clock's start to the shutdown, at the probe's priority
    # (it ends within ms of the run's span; it starts later by its interpreter's start, at normal priority beside
    # the graph's FIFO threads)
    probe, span = rt["machine_wakeup"], rt["running"]["wall_time_s"]
    assert probe["realtime_priority"] is _fifo_allowed(PRIORITY)
    assert span - 3.0 <= probe["span_s"] <= span + 0.5 and probe["wakeups"] >= 1, (probe, span)
    assert rt["recording"]["topics"].get("/clock", 0) == 0
    # times count from the fake BOW's clock origin (from the epoch they would be ~1.8e9 s): the clock ran for the
    # path and its tail (plus the watch's lag); the recording goes on until the controllers have exited and the
    # robot is at rest, so its end is bounded by how they exit (below), not by the path
    assert 2.0 + 3.0 + 0.5 - 0.5 <= rt["running"]["sim_time_s"] <= 2.0 + 3.0 + 0.5 + 3.0, rt["running"]
    assert rt["running"]["sim_time_s"] <= rt["sim_time_s"] < 1e6
    # every controller left on SIGTERM soon, as under `ros2 run` (0.2-0.6 s seen beside two busy loops; a killed
    # one's log ends with its threads' stacks)
    exits = rt["process_exits"]
    slow = {n: (out / f"{n}.log").read_text()[-4000:] for n, e in exits.items() if e["killed"] or e["s"] > 5.0}
    assert set(exits) >= {"task_controller", "wholebody_qp", "fake_bow"} and not slow, (exits, slow)
    origin = float(rt["node_status"]["fake_bow: fake BOW"]["values"]["clock_origin"])
    assert wall0 < origin < time.time()
    with open(out / "recording.mcap", "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(topics=[bow.JOINT_STATES.name]):
            stamp = ros_io.time_from_msg(deserialize_message(message.data, JointState).header.stamp)
            assert abs(stamp - message.log_time * 1e-9) < 10.0  # one wall clock (sim time would be ~1.8e9 s off)
            assert stamp >= origin - 1e-6


@SHARED_RUNS
def test_separate_processes_give_the_same_run(ground_truth_run, tmp_path_factory):
    # a second more to settle: over loopback DDS the graph's start-up takes longer (on a loaded machine the
    # robot was still closing on the sheet 2 s in, the walk's V/V* 1.16 against 1.08), and the walk is compared
    procs, out = _run(tmp_path_factory, "processes", perception="ground_truth", processes=True, start_delay=3.0)
    assert procs["completed"] and procs["stopped_safely"], procs["reason"]
    assert procs["mode"] == "processes"
    assert set(procs["cpu_share"]) >= {"fake_bow", "ground_truth_hands", "pose_lookup", "task_controller",
                                       "wholebody_qp"}
    assert np.linalg.norm(_final_base(out)[:2] - _final_base(ground_truth_run[1])[:2]) < 0.03
    walk, walk_one = _phase(procs, "back up"), _phase(ground_truth_run[0], "back up")
    assert walk["tracking_error"]["position_m"]["mean"] == pytest.approx(
        walk_one["tracking_error"]["position_m"]["mean"], abs=0.008)
    assert walk["strain"]["ratio_to_optimum_mean"] == pytest.approx(walk_one["strain"]["ratio_to_optimum_mean"],
                                                                    abs=0.05)
    _assert_the_qp_kept_commanding(out, 3.0, 3.0 + SHORT["duration"])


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
