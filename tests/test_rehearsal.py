"""The physical BOW's graph against stand-ins of the lab's hosts (``bow-cloth rehearse``), shortened."""
from __future__ import annotations

import json

import pytest

from bow_cloth_bringup.rehearsal import RehearsalConfig, rehearse

# on the wall clock: never beside the other wall-clock run (test_cotransport's WALL_CLOCK group)
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("wall_clock")]


def test_the_graph_commands_the_standin_arms_and_stops_when_a_host_dies(ros_domain, tmp_path):
    s = rehearse(RehearsalConfig(out=str(tmp_path), duration=5.0, kill="arms", domain_id=ros_domain, quiet=True))
    assert json.loads((tmp_path / "summary.json").read_text()) == s
    assert not s["nodes_died"]
    # the QP's commands reached the stand-in's arms: they moved, as /joint_states (from the host) shows; how many
    # of them move the arms depends on the machine's load (on the wall clock the task controller holds while its
    # inputs are stale: 73 while a parameter sweep loaded both cores, 501 of 501 on a quiet one), so the non-zero
    # ones are counted, not timed
    assert s["arm_commands"] > 200 and s["arm_commands_nonzero"] > 20
    assert s["arm_joint_travel_rad"] > 0.01
    # (it tracked: the window starts only then; at its end it may hold, if the hands aged on a loaded machine)
    # the Kinect stand-in's frames come through the bridge through the window, up to its end; at what rate is the
    # machine's (15 Hz on a quiet one, 4.4 Hz seen beside a fault run on the other core: the watcher is a
    # normal-priority reader beside the control path's FIFO threads)
    assert s["camera_rate_hz"] > 1.0 and s["camera_last_frame_age_s"] < 1.0
    assert s["task_controller"]["camera_status_seen"] == "True"  # it holds on the Kinect bridge's ERROR
    # the arms' host died: the graph went on publishing, and every command was zero (the 0.2-s figure is the
    # rehearsal's; here only that it happened, well within a second)
    assert s["commands_after_kill"]["arm"] > 10 and s["commands_after_kill"]["base"] > 10
    assert s["arm_zero_after_kill_s"] < 1.0 and s["base_zero_after_kill_s"] < 1.0
    assert s["control_deadline_misses"] is not None and s["control_worst_lateness_ms"] is not None
    assert sum(s["control_deadline_misses_by_loop"].values()) == s["control_deadline_misses"]
    assert set(s["control_deadline_misses_by_loop"]) == {"task_controller", "wholebody_qp"}
    # on the wall clock every miss of the window is put down to a cause (the start-up's are subtracted alike)
    assert set(s["control_deadline_misses_by_cause"]) == {"running", "cpu_wait", "asleep", "unknown"}
    assert sum(s["control_deadline_misses_by_cause"].values()) == s["control_deadline_misses"]
    # the machine's own wake-ups beside the loops, through the window (less its interpreter's start, at normal
    # priority beside the graph's FIFO threads; plus the window's last check, every 0.2 s)
    probe = s["machine_wakeup"]
    assert s["duration_s"] - 3.0 <= probe["span_s"] <= s["duration_s"] + 1.0 and probe["wakeups"] >= 1, probe
