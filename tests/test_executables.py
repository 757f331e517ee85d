"""Every node starts the way `ros2 run` finds it, and the `bow-cloth` front door answers --help.

`ros2 run PKG EXE` (ros2run) resolves ``ament_index_python.get_package_prefix(PKG)`` and then runs the one
executable file ``<prefix>/lib/PKG/EXE``; this test does exactly that, in a subprocess on the test's domain.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_prefix, get_package_share_directory
from conftest import spin_until
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from bow_cloth_control import interface as bow
from bow_cloth_control import ros_io
from bow_cloth_control.executor import LeanExecutor

pytestmark = pytest.mark.slow

PACKAGES = ("bow_cloth_perception", "bow_cloth_planner", "bow_cloth_control", "bow_sim_bridge", "bow_robot_bridge")
# package -> {node executable: node name}
EXECUTABLES = {"bow_sim_bridge": {"fake_bow": "fake_bow", "ground_truth_hands": "ground_truth_hands"},
               "bow_cloth_perception": {"hand_extraction": "hand_extraction"},
               "bow_cloth_control": {"task_controller": "task_controller", "wholebody_qp": "wholebody_qp"},
               "bow_cloth_planner": {"pose_lookup": "pose_lookup"},
               # against no robot: they start, say the hosts are out of reach, and stop cleanly on a signal
               "bow_robot_bridge": {"arms": "baxter_arms", "kinect": "kinect", "commanded_odom": "commanded_odom"}}


def stop(proc: subprocess.Popen, sig=signal.SIGTERM) -> str:
    """Signal a node process and collect its output (killed if it does not exit in 15 s)."""
    proc.send_signal(sig)
    try:
        return proc.communicate(timeout=15)[0]
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.communicate()[0]


def ros2run_executable(package: str, executable: str) -> Path:
    """What ros2run.api.get_executable_path does: the single match under <prefix>/lib/<package>."""
    prefix = Path(get_package_prefix(package))
    matches = [p for p in (prefix / "lib" / package).glob(executable) if p.is_file() and os.access(p, os.X_OK)]
    assert len(matches) == 1, f"{executable} not found (or not executable) under {prefix / 'lib' / package}"
    return matches[0]


@pytest.mark.parametrize("package", PACKAGES)
def test_package_is_registered(package):
    assert Path(get_package_prefix(package)) == Path(sys.prefix)
    manifest = ET.parse(Path(get_package_share_directory(package)) / "package.xml").getroot()
    assert manifest.findtext("name") == package
    assert manifest.find("export").findtext("build_type") == "ament_python"


NODES = [(pkg, exe) for pkg, exes in EXECUTABLES.items() for exe in exes]


@pytest.mark.parametrize("package,executable", [n for n in NODES if n[1] != "fake_bow"])
def test_node_starts_like_ros2_run_and_joins_the_graph(package, executable, ros_context):
    path = ros2run_executable(package, executable)
    proc = subprocess.Popen([str(path)], env=dict(os.environ), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    node = Node("watcher", context=ros_context)
    ex = LeanExecutor(context=ros_context)
    ex.add_node(node)
    name = EXECUTABLES[package][executable]
    try:
        assert spin_until(ex, lambda: name in node.get_node_names() or proc.poll() is not None, 20.0)
        assert proc.poll() is None, proc.communicate()[0]
        spin_until(ex, lambda: proc.poll() is not None, 1.0)  # let it finish starting
        assert proc.poll() is None, proc.communicate()[0]
        proc.send_signal(signal.SIGUSR1)  # its threads' stacks, for a process stuck on its way out
        spin_until(ex, lambda: proc.poll() is not None, 0.5)
        assert proc.poll() is None, proc.communicate()[0]
    finally:
        output = stop(proc)
        ex.remove_node(node)
        node.destroy_node()
        ex.shutdown()
    assert proc.returncode == 0 and "Traceback" not in output, output
    assert "most recent call first" in output and "node_main.py" in output, output  # where it was, from run() down


@pytest.mark.parametrize("stop_signal", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("package,executable", [("bow_sim_bridge", "fake_bow")])
def test_fake_bow_starts_like_ros2_run_moves_and_stops_on_a_signal(package, executable, stop_signal, ros_context):
    path = ros2run_executable(package, executable)
    # a shell starts background jobs with SIGINT ignored and children inherit that: give it back, as a terminal would
    proc = subprocess.Popen([str(path), "--ros-args", "-p", "camera_rate:=0.0"], env=dict(os.environ),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    node = Node("watcher", context=ros_context)
    ex = LeanExecutor(context=ros_context)
    ex.add_node(node)
    clocks, odom = [], []
    node.create_subscription(Clock, bow.CLOCK.name, clocks.append, ros_io.qos(bow.CLOCK))
    node.create_subscription(Odometry, bow.ODOM.name, odom.append, ros_io.qos(bow.ODOM))
    cmd_vel = node.create_publisher(TwistStamped, bow.CMD_VEL.name, ros_io.qos(bow.CMD_VEL))
    try:
        assert spin_until(ex, lambda: (len(clocks) > 10 and cmd_vel.get_subscription_count() > 0)
                          or proc.poll() is not None, 20.0)
        assert proc.poll() is None, proc.communicate()[0]
        assert ros_io.time_from_msg(clocks[-1].clock) > ros_io.time_from_msg(clocks[0].clock)
        # a hand-written command from another process moves it as the unicycle model says
        command = TwistStamped()
        command.twist.linear.x, command.twist.angular.z = 0.3, 0.2
        for _ in range(25):
            cmd_vel.publish(command)
            spin_until(ex, lambda: False, 0.02)
        assert spin_until(ex, lambda: odom[-1].twist.twist.linear.x == 0.3, 5.0)
        assert odom[-1].twist.twist.angular.z == 0.2 and odom[-1].pose.pose.position.x > 0.0
    finally:
        output = stop(proc, stop_signal)
        ex.remove_node(node)
        node.destroy_node()
        ex.shutdown()
    assert proc.returncode == 0, output
    assert "Traceback" not in output, output


def test_invalid_parameter_exits_with_one_clear_line(ros_domain):
    path = ros2run_executable("bow_sim_bridge", "fake_bow")
    proc = subprocess.run([str(path), "--ros-args", "-p", "physics_rate:=-5.0"], env=dict(os.environ),
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    errors = [line for line in proc.stderr.splitlines() if line.startswith("fake_bow:")]
    assert errors == ["fake_bow: parameter 'physics_rate' = -5.0 out of range: allowed [30, 2000] Hz"]
    assert "Traceback" not in proc.stderr


@pytest.mark.parametrize("package,executable,param,value", [
    ("bow_sim_bridge", "fake_bow", "person_path", "no_such_path"),
    ("bow_sim_bridge", "fake_bow", "state_rate", "0.0"),
    ("bow_sim_bridge", "fake_bow", "cloth_structural_stiffness", "0.0"),
    ("bow_sim_bridge", "fake_bow", "cloth_iterations", "0"),
    ("bow_sim_bridge", "ground_truth_hands", "rate", "0.0"),
    ("bow_cloth_perception", "hand_extraction", "glove_radius", "-0.01"),
    ("bow_cloth_planner", "pose_lookup", "table_path", "/no/such/table.json"),
    ("bow_cloth_control", "task_controller", "gain_position", "-1.0"),
    ("bow_cloth_control", "task_controller", "reach_file", "/no/such/reach.json"),
    ("bow_cloth_control", "task_controller", "predict_horizon", "0.3"),
    ("bow_cloth_control", "wholebody_qp", "control_rate", "0.0"),
    ("bow_robot_bridge", "arms", "reconnect_min", "10.0"),  # above reconnect_max (5 s)
    ("bow_robot_bridge", "kinect", "reconnect_min", "10.0"),
])
def test_every_node_rejects_a_bad_parameter_with_one_line(package, executable, param, value, ros_domain):
    """Negative gains, unknown paths, missing files, non-positive rates: exit 2 and one line that names the
    parameter and what is allowed (or why it cannot be used), no traceback."""
    path = ros2run_executable(package, executable)
    proc = subprocess.run([str(path), "--ros-args", "-p", f"{param}:={value}"], env=dict(os.environ),
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    errors = [line for line in proc.stderr.splitlines() if line.startswith(f"{executable}:")]
    assert len(errors) == 1 and f"parameter '{param}'" in errors[0], proc.stderr
    assert "allowed" in errors[0] or "cannot" in errors[0] or "unknown" in errors[0], errors[0]
    assert "Traceback" not in proc.stderr


def _bin(name: str) -> str:
    return str(Path(sys.prefix) / "bin" / name)


def test_console_scripts_exist():
    for script in ("bow-cloth", "bow-fake-bow", "bow-hand-extraction", "bow-task-controller", "bow-wholebody-qp",
                   "bow-pose-lookup", "bow-build-lookup", "bow-ground-truth-hands"):
        assert os.access(_bin(script), os.X_OK), script


@pytest.mark.parametrize("argv", [["--help"], ["run", "--help"], ["bench", "--help"], ["build-lookup", "--help"],
                                  ["plot-lookup", "--help"], ["results", "--help"], ["check", "--help"],
                                  ["faults", "--help"], ["bringup", "--help"], ["reach", "--help"]])
def test_front_door_help(argv):
    proc = subprocess.run([_bin("bow-cloth"), *argv], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert "usage: bow-cloth" in proc.stdout


def test_build_lookup_is_reachable_with_ros2_run():
    path = ros2run_executable("bow_cloth_planner", "build_lookup")
    proc = subprocess.run([str(path), "--help"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and "usage: build_lookup" in proc.stdout and "--max-evaluations" in proc.stdout


def test_front_door_rejects_unknown_path(ros_domain):
    proc = subprocess.run([_bin("bow-cloth"), "run", "no_such_path"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "unknown path 'no_such_path'" in proc.stderr
