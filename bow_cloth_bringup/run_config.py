"""What one co-transport run is: the path, how the graph runs, what it injects and records."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from bow_cloth_bringup.faults import FAULTS
from bow_cloth_control.resources import CONTROLLER_PROFILES

PATH_NAMES = ("backwards_turn", "forward_park", "rotate_in_place")
# the paper's figure times (path time [s]): fig. 8 (5, 12, 18 s); fig. 10 (a: initial rotation, b: backing
# up, c: final rotation; the paper gives no times); fig. 12 (the antagonistic rotation, no times given)
KEYFRAMES = {"backwards_turn": (5.0, 12.0, 18.0), "forward_park": (6.0, 19.0, 34.0),
             "rotate_in_place": (4.0, 8.0, 12.0), "backwards_turn_tight": (5.0, 9.0, 14.0),
             "rotate_in_place_fast": (2.0, 4.0, 6.0)}


@dataclass
class RunConfig:
    path: str = "backwards_turn"
    out: str = "results/backwards_turn"
    # sim seconds per wall second at most (the fake BOW paces itself); None: as fast as the graph allows. Either
    # way the simulation waits for the controllers (lock-step), so a run's result does not depend on the machine
    real_time_factor: float | None = None
    real_time: bool = False  # the wall clock, as against the robot: no /clock, every node use_sim_time:=false
    perception: str = "camera"  # "camera": hand extraction; "ground_truth": the person's true hands
    controller: str = "ours"  # the controllers' profile: "ours" (config/*.yaml) or "paper" (config/paper/)
    feed_forward: bool | None = None  # eq. 5's feed-forward on or off; None: the profile's
    predict: bool | None = None  # the predictive layer (the plan the QP follows); None: the profile's
    processes: bool = False  # each node its own `ros2 run` process
    # of a one-process run, these controller nodes as `ros2 run` processes of their own (a node fault's node: its
    # process to kill, the rest on this process's executor, at that layout's speed)
    own_process: tuple = ()
    # real_time as processes: the fake BOW's and the 100 Hz loops' threads at SCHED_FIFO once the clock runs, the
    # camera's renderer below them, as on a robot computer
    realtime_priority: bool = True
    start_delay: float = 3.0  # [s] the sheet settles before the person walks
    duration: float | None = None  # [s] of path time to run; None: the whole path
    tail: float = 1.0  # [s] after the path (or after the robot stopped)
    max_hold: float = 2.0  # [s] the run ends when the robot has held still this long after following
    cloth_rate: float | None = None  # [Hz] sheet steps per sim second; None: config/fake_bow.yaml's (the table's)
    executor: str = "lean"  # of this process: lean (LeanExecutor), single, multi or events (rclpy's)
    keyframes: tuple | None = None  # path times; None: the paper's
    domain_id: int | None = None
    quiet: bool = False
    overrides: dict = field(default_factory=dict)  # node name -> {param: value}, on top of config/*.yaml
    person_path: str = ""  # what the fake BOW is given (set by run(): the path, or its cut copy)
    record_images: bool = True  # False: the recording leaves out the camera images (long soaks)
    plots: bool = True  # False: summary.json only, no strain, paths or key-frame plots (the fault suite's runs)
    fault: str = ""  # a fault of bow_cloth_bringup.faults.FAULTS to inject, or none
    fault_start: float = 2.0  # [s] of path time
    fault_duration: float = 1.0  # [s]
    memory_period: float = 5.0  # [s] of wall time between samples of each process's resident memory

    def __post_init__(self):
        if self.controller not in CONTROLLER_PROFILES:
            raise ValueError(f"controller must be one of {', '.join(CONTROLLER_PROFILES)}, not {self.controller!r}")
        if self.perception not in ("camera", "ground_truth"):
            raise ValueError(f"perception must be 'camera' or 'ground_truth', not {self.perception!r}")
        if self.real_time_factor is not None and not (self.real_time_factor > 0
                                                      and math.isfinite(self.real_time_factor)):
            raise ValueError(f"real_time_factor must be positive, not {self.real_time_factor}")
        if self.real_time and self.real_time_factor is not None:
            raise ValueError("real_time runs on the wall clock: a real_time_factor does not apply")
        if self.real_time and self.fault:
            raise ValueError("faults are injected and judged on the sim clock: not with real_time")
        if isinstance(self.own_process, str):
            raise ValueError(f"own_process is a sequence of node names, not the string {self.own_process!r}")
        self.own_process = tuple(self.own_process)
        if self.own_process and (self.processes or "fake_bow" in self.own_process):
            raise ValueError("own_process names controller nodes beside a one-process run: not with processes, "
                             "not the fake BOW")
        if self.start_delay < 0 or self.tail < 0 or (self.duration is not None and self.duration <= 0):
            raise ValueError("start_delay and tail must be >= 0 and duration > 0")
        if self.fault:
            if self.fault not in FAULTS:
                raise ValueError(f"unknown fault {self.fault!r} (known: {', '.join(FAULTS)})")
            spec = FAULTS[self.fault]
            if spec.needs_own_process and not (self.processes or spec.node in self.own_process):
                raise ValueError(f"fault {self.fault!r} kills a node's process: it needs {spec.node} in a process "
                                 "of its own (not --no-processes)")
            if spec.on_camera and self.perception != "camera":
                raise ValueError(f"fault {self.fault!r} acts on the camera's chain: it needs camera perception")
            if self.fault_start < 0 or self.fault_duration <= 0:
                raise ValueError("fault_start must be >= 0 and fault_duration > 0")
