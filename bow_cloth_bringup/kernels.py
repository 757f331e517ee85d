"""Every package's numba kernels into numba's cache at once, the compile split across two processes.

After an install or a change of ``bow_cloth_control/compiled.py`` the controllers' kernels take ~20 s to
compile on one core, and every process that needs them before they are cached compiles them itself: the QP's
and the task controller's ``ros2 run`` processes side by side, or two test workers. Compiled here first, in two
processes of about equal work (the QP's kernels; the kinematics' with the sheet's, the floor's and the Kinect
registration's), they are compiled once, in about half the time, and every later process loads them (~0.4 s).
"""
from __future__ import annotations

import subprocess
import sys
import time

import numpy as np

from bow_cloth_control import compiled

# each a process's work: statements run with ``python -c`` (imports included), about half of it each
PARTS = (
    "from bow_cloth_control import compiled; compiled.warm_up_qp()",
    "from bow_cloth_control import compiled; compiled.warm_up_kinematics()\n"
    "from bow_sim_bridge import floor, sheet_solver; sheet_solver.warm_up(); floor.warm_up()\n"
    "from bow_robot_bridge import registration; registration.warm_up()",
)


def cached() -> bool:
    """Whether the controllers' kernels come from numba's cache in this process: one small kernel is loaded or
    compiled (~1 ms either way) and says which. Numba keeps or drops a source file's kernels together (its
    index holds the file's time stamp), so one of them answers for all."""
    p = np.zeros(3)
    compiled.hand_frame(p, p + 1.0, 1e-6)
    return not compiled.hand_frame.stats.cache_misses


def compile_all(timeout: float = 600.0) -> float | None:
    """Compile every kernel in :data:`PARTS`'s processes side by side, unless the controllers' kernels are
    cached already; then load them here. Returns the seconds the compile took, or None if nothing was compiled.
    A part that fails raises, with its process's last lines."""
    if cached():
        compiled.warm_up()
        return None
    t0 = time.perf_counter()
    procs = [subprocess.Popen([sys.executable, "-c", part], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                              text=True) for part in PARTS]
    failed = []
    for part, proc in zip(PARTS, procs):
        try:
            _, err = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            _, err = proc.communicate()
        if proc.returncode != 0:
            failed.append(f"{part!r} exited {proc.returncode}: {err.strip().splitlines()[-3:]}")
    if failed:
        raise RuntimeError("compiling the kernels failed: " + "; ".join(failed))
    seconds = time.perf_counter() - t0
    compiled.warm_up()
    return seconds
