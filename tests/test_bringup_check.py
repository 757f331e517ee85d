"""``bow-cloth check`` against the fake BOW (everything passes) and against nothing (every check fails)."""
import threading

import pytest
from rclpy.parameter import Parameter

from bow_cloth_bringup.bringup_check import run_checks
from bow_cloth_control.executor import LeanExecutor
from bow_sim_bridge.fake_bow_node import FakeBow


@pytest.mark.slow  # pybullet or whole nodes: the quick set stays under 2 minutes
def test_check_passes_against_the_fake_bow(ros_context, ros_domain):
    sim = FakeBow(context=ros_context, parameter_overrides=[Parameter("cloth", value=False)])
    ex = LeanExecutor(context=ros_context)
    ex.add_node(sim)
    spinner = threading.Thread(target=ex.spin, daemon=True)
    spinner.start()
    try:
        checks = run_checks(timeout=4.0, domain_id=ros_domain, print_lines=False)
    finally:
        ex.shutdown()
        sim.destroy_node()
    failed = [c.line() for c in checks if not c.ok]
    assert not failed
    names = {c.name for c in checks}
    assert {"rate /joint_states", "joint names", "robot_description", "camera color", "camera depth",
            "clock /joint_states", "controller /cmd_vel"} <= names


def test_check_fails_without_a_robot(ros_domain, capsys):
    checks = run_checks(timeout=1.0, domain_id=ros_domain)
    assert not any(c.ok for c in checks if c.name != "clock")
    assert "FAIL:" in capsys.readouterr().out
