"""Fault injection into the co-transport run, every fault of FAULTS: the robot's commands go to zero in time, no
bad message moves it, the nodes count every bad message they refuse, nothing crashes, no limit is crossed, the
robot follows again afterwards (the span error back below the fault's bound in its time), and the summary and
recording are complete.

The verdicts come from :mod:`recording_reader`, which reads the run's MCAP recording on its own (the sim's joint
states and odometry, the commands sent, the injected messages, the ground truth): not from
``faults.evaluate``, whose row (what docs/reliability.md shows) must then agree with it."""
import math
import warnings

import domain_coordinator
import numpy as np
import pytest
import recording_reader as rr
import yaml

from bow_cloth_bringup import fault_suite
from bow_cloth_bringup.faults import FAULTS, REFERENCE_WINDOW, SAFE_MARGIN, STOP_MARGIN
from bow_cloth_control.resources import config_dir

pytestmark = pytest.mark.slow

T_FAULT = fault_suite.START_DELAY + fault_suite.FAULT_START  # [s] sim time at which every fault begins
T_END = T_FAULT + fault_suite.FAULT_DURATION
TASK_STATUS = "task_controller: task controller"
# evaluate and the reader compute the same recovery from separate code (the controllers' compiled kinematics, and
# general-robotics-toolbox's of the recorded URDF), which agree to round-off: a joint-state period (1/120 s) of
# slack for a sample on which the two land on either side of the bound
AGREE_S = 0.01  # [s]


def run_fault(name: str, out) -> tuple:
    """(evaluate's row, the reader's Record of the recording, the run's folder) of one fault's run."""
    with domain_coordinator.domain_id() as domain, pytest.MonkeyPatch.context() as mp:
        mp.setenv("ROS_DOMAIN_ID", str(domain))
        (row,) = fault_suite.run_suite(str(out), doc=None, names=[name])
    return row, rr.read(out / name / "recording.mcap"), out / name


def _fault_start(rec, name: str) -> float:
    """When the input became untrustworthy: the first bad message on its topic (message faults), else the
    schedule's start."""
    bad = rr.bad_messages(rec, name)
    return bad[0] if bad else T_FAULT


def _check_complete_and_alive(rec, folder, row):
    problems = rr.completeness(rec, folder / "summary.json")
    assert problems == [], (problems, row["reason"])
    assert row["summary_complete"] and row["recording_complete"], row
    assert not row["reason"].startswith(("a node died", "a callback raised")), row["reason"]
    # at rest once the controllers were shut down (the fake BOW told they left, or, a process of its own, on its
    # own command timeouts)
    at_rest = bool(np.all(rec.joints[-1, 15:29] == 0.0) and np.all(rec.odom[-1, 4:6] == 0.0))
    assert at_rest and row["stopped_safely"], ("not at rest at the end", row["reason"])


def _check_limits(rec, row):
    crossed = rr.limit_crossings(rec, rr.limits(rec))
    assert crossed == {"position": None, "velocity": None, "base": None}, crossed
    assert row["limits_crossed"] == [], row


def _check_safe(rec, spec, t0: float, row) -> float | None:
    """The robot's command is all zero (or, with nobody commanding, the robot at rest) within the spec's bound of
    ``t0``, and stays zero to the fault's end; returns the time to it [s]."""
    due = spec.timeout + SAFE_MARGIN
    if spec.criterion == "rest":
        t = rr.first_rest(rec, t0)
    elif spec.criterion == "stop":
        t_stop = rr.first_status_with(rec, TASK_STATUS, "mode", "stopped")
        assert t_stop is not None, "the task controller never said it stopped"
        t = rr.first_zero_command(rec, t0, math.inf)
        due = t_stop + STOP_MARGIN - t0
    else:
        t = rr.first_zero_command(rec, t0, T_END)
    if not spec.expect_stop:
        return None if t is None else t - t0
    assert t is not None and t - t0 <= due, f"safe after {None if t is None else t - t0} s, due {due:.3f} s"
    assert row["safe_in_time"], row
    return t - t0


def _check_recovered(rec, spec, row) -> float | None:
    """The span error is back below the spec's bound within its time of the fault's end and stays there; evaluate
    says the same. Returns the recovery time [s] (None for the path fault, which has no recovery)."""
    if spec.kind == "path":
        assert row["recovered"] is None
        return None
    err = rr.task_error(rec, T_FAULT, REFERENCE_WINDOW)
    t = rr.recovery_time(err, T_END, spec.recovery_error)
    peak = float(np.max(err[err[:, 0] >= T_FAULT, 1]))
    if spec.name == "flood_arm_command" and (t is None or t > spec.recovery_time):
        # valid commands the robot cannot tell from the QP's: how far the flood drives the arms depends on how its
        # 1 kHz interleaves with the QP's 100 Hz; with the task frame past the task controller's give-up limits for
        # its give-up time (seen: 46 deg against 45) the designed answer is that give-up, a latched safe stop (the
        # robot at rest is checked above), not a recovery
        gave_up = int(rr.status_values(rec, TASK_STATUS).get("give_ups", 0)) - \
            int(rr.status_values(rec, TASK_STATUS, before=T_FAULT).get("give_ups", 0))
        assert gave_up >= 1, f"neither recovered ({t}) nor given up (span error peak {peak:.3f} m)"
        assert row["recovered"] is False, row
        return None
    assert t is not None and t <= spec.recovery_time, \
        f"span error not below {spec.recovery_error} m within {spec.recovery_time} s: {t} (peak {peak:.3f} m)"
    assert row["recovered"] and abs(row["recovery_s"] - t) <= AGREE_S, (row, t)
    return t


def _check_counted(rec, spec, row) -> tuple[int, int] | None:
    """Every bad message found on its topic was counted as rejected by the node that must refuse it (the rise of
    its /diagnostics count from before the fault), and no bad message made the robot move. Returns (counted,
    bad messages)."""
    name = spec.name
    if not spec.counted_by:
        return None
    bad = rr.bad_messages(rec, name)
    n_bad = len(bad)
    assert n_bad >= 10, f"only {n_bad} bad messages"
    counted = rr.counted_between(rec, *spec.counted_by, bad[0])
    if name == "absurd_hands":
        # the task controller refuses an out-of-reach target at each 100 Hz tick it is the newest: every absurd
        # desired frame the lookup passed on counts at least once, and rejections last from the first one on
        far = rr.far_desired_frames(rec)
        task = yaml.safe_load((config_dir() / "task_controller.yaml").read_text())["task_controller"]
        p = task["ros__parameters"]
        # and after the last one until it is too old (target_timeout) or has left the feed-forward window: the
        # window ends at the newest sample's stamp, so only the first desired frame stamped a window after the last
        # absurd one drops it, on its arrival (a camera period later, plus the pipeline's latency, measured here)
        camera = yaml.safe_load((config_dir() / "fake_bow.yaml").read_text())["fake_bow"]["ros__parameters"]
        latency = max(t - stamp for t, stamp in rec.desired_stamps if t > far[-1])
        after = max(p["target_timeout"], p["feed_forward_window"] + 1.0 / camera["camera_rate"] + latency)
        ticks = math.ceil((far[-1] - far[0] + after) * p["control_rate"]) + 1
        assert len(far) >= 1 and len(far) <= counted <= ticks, (len(far), counted, ticks)
    else:  # one rejection per bad message: the nodes' queues (10 deep for these inputs) keep every one
        assert counted == n_bad, (counted, n_bad)
    assert row["rejections_counted"] == counted, (row, counted)
    _check_no_bad_motion(rec, spec, bad)
    return counted, n_bad


def _check_no_bad_motion(rec, spec, bad):
    """No bad message led to a non-zero command or to motion."""
    if spec.expect_stop:  # zero from the bound on, while bad messages kept coming
        late = rr.nonzero_commands(rec, bad[0] + spec.timeout + SAFE_MARGIN, bad[-1])
        assert late == [], f"non-zero commands at {late[:5]} while bad messages came"
    else:  # the bad input was dropped: the robot kept following through the fault
        err = rr.task_error(rec, T_FAULT, REFERENCE_WINDOW)
        during = err[(err[:, 0] >= bad[0]) & (err[:, 0] <= bad[-1] + 0.5), 1]
        assert np.max(during) < spec.recovery_error, f"span error {np.max(during):.3f} m during the fault"
    if spec.name in ("nan_hands", "inf_hands", "zero_width_hands"):  # the lookup passed on no frame meanwhile
        # (but one of good hands already on their way when the first bad frame came: 50 ms for that)
        passed = [t for t, _ in rec.desired if bad[0] + 0.05 < t <= bad[-1]]
        assert passed == [], f"desired frames at {passed[:5]} while invalid human frames came"
    if spec.name == "malformed_arm_command":  # the 13 values (0.1 rad/s) never reached the joints
        moved = np.all(np.abs(rec.joints[:, 15:28] - 0.1) < 1e-6, axis=1)
        assert not moved.any(), rec.joints[moved, 0]


@pytest.mark.parametrize("name", list(FAULTS))
def test_fault(name, tmp_path):
    check_run(name, *run_fault(name, tmp_path))


def check_run(name: str, row: dict, rec, folder) -> None:
    """Every verdict on one fault's run."""
    spec = FAULTS[name]
    overruns = int(rr.status_values(rec, "fake_bow: fake BOW").get("overruns", 0))
    if overruns:  # the sim fell behind its pace: the reaction times are then partly the machine's load
        warnings.warn(f"{name}: the fake BOW counted {overruns} overruns", stacklevel=1)
    _check_complete_and_alive(rec, folder, row)
    # the hands came from where the fault's spec says: hand extraction's statuses only in a camera run
    assert row["hands"] == spec.perception, row["hands"]
    assert bool(rr.status_values(rec, "hand_extraction: hand extraction")) == (spec.perception == "camera")
    _check_limits(rec, row)
    t_safe = _check_safe(rec, spec, _fault_start(rec, name), row)
    t_rec = _check_recovered(rec, spec, row)
    counts = _check_counted(rec, spec, row)
    print(f"{name}: time to safe {t_safe}, recovery {t_rec}, counted/bad {counts}, overruns {overruns}")


def test_unknown_or_impossible_faults_are_refused():
    from bow_cloth_bringup.cotransport import RunConfig

    with pytest.raises(ValueError, match="unknown fault"):
        RunConfig(fault="gremlins")
    with pytest.raises(ValueError, match="needs wholebody_qp in a process of its own"):
        RunConfig(fault="kill_wholebody_qp")
    for name in ("camera_drop", "camera_freeze", "wrong_encoding"):  # nothing to act on without the camera
        with pytest.raises(ValueError, match="needs camera perception"):
            RunConfig(fault=name, perception="ground_truth")
    with pytest.raises(ValueError, match="needs camera perception"):
        RunConfig(fault="kill_hand_extraction", processes=True, perception="ground_truth")
    assert RunConfig(fault="joint_states_freeze", perception="ground_truth").perception == "ground_truth"


def test_a_fault_run_takes_the_suite_s_hands_unless_told():
    """`bow-cloth run --fault NAME` without --perception runs the fault as its row in docs/reliability.md."""
    from bow_cloth_bringup import cli

    for name, spec in FAULTS.items():
        assert cli._fault_perception(name) == spec.perception
    assert {spec.perception for spec in FAULTS.values()} == {"camera", "ground_truth"}
    assert cli._fault_perception(None) == "camera" and cli._fault_perception("gremlins") == "camera"
    assert cli.parser().parse_args(["run", "--fault", "nan_hands"]).perception is None  # so the fault decides


def test_a_run_is_as_processes_where_it_must_be_unless_told(tmp_path):
    """`bow-cloth run --real-time` starts every node as its own process (as on the robot); `--fault kill_*` the
    killed node alone (a process to kill), unless told `--processes`; every fault's default run is one RunConfig
    accepts; `--no-processes` is kept, and refused for a kill."""
    from bow_cloth_bringup import cli
    from bow_cloth_bringup.cotransport import RunConfig

    def layout(*argv):
        return cli._layout(cli.parser().parse_args(["run", *argv]))

    assert layout() == {"processes": False, "own_process": ()}
    assert layout("--real-time")["processes"] and layout("--processes")["processes"]
    assert layout("--real-time", "--no-processes") == {"processes": False, "own_process": ()}
    for name, spec in FAULTS.items():
        assert layout("--fault", name) == {"processes": False, "own_process": (spec.node,) * spec.needs_own_process}
        RunConfig(fault=name, perception=cli._fault_perception(name), **layout("--fault", name))
    assert layout("--fault", "kill_task_controller", "--processes") == {"processes": True, "own_process": ()}
    with pytest.raises(ValueError, match="needs task_controller in a process of its own"):
        RunConfig(fault="kill_task_controller", perception="ground_truth",
                  **layout("--fault", "kill_task_controller", "--no-processes"))
    with pytest.raises(ValueError, match="needs task_controller in a process of its own"):
        RunConfig(fault="kill_task_controller", own_process=("wholebody_qp",))
    for bad in (dict(processes=True, own_process=("pose_lookup",)), dict(own_process=("fake_bow",))):
        with pytest.raises(ValueError, match="own_process names controller nodes"):
            RunConfig(**bad)
    with pytest.raises(ValueError, match="a sequence of node names, not the string 'pose_lookup'"):
        RunConfig(own_process="pose_lookup")
    from bow_cloth_bringup.graph import RunningGraph, node_names

    cfg = RunConfig(perception="ground_truth", own_process=("hand_extraction",))
    with pytest.raises(ValueError, match="hand_extraction not in this run's graph"):
        RunningGraph(cfg, node_names(cfg), tmp_path / "recording.mcap", tmp_path)
