"""Every package's numba kernels into numba's cache at once, the compile split across two processes.

After an install or a change of ``bow_cloth_control/compiled.py`` the controllers' kernels take ~20 s to
compile on one core, and every process that needs them before they are cached compiles them itself: the QP's
and the task controller's ``ros2 run`` processes side by side, or two test workers. Compiled here first, in two
processes of about equal work (the QP's kernels; the kinematics' with the sheet's, the floor's and the Kinect
registration's), they are compiled once, in ~85 % of one process's time (each process compiles the numpy
helpers its kernels use: 18.5 s against 22.1 s here), and every later process loads them (~0.4 s).
"""
from __future__ import annotations

import subprocess
import sys
import tempfile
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
    """Whether the controllers' kernels need no compile: one small kernel of ``compiled.py`` is loaded (or
    compiled, and then cached) here, ~0.4 s with numba's own start, and the change in its cache-miss count says
    which (nothing new if this process has it already). Numba keys a file's cached kernels to the file's
    contents, so the one answers for that file's others: ~90 % of the compile. A changed ``sheet_solver.py``,
    ``floor.py`` or ``registration.py`` is not seen (its few seconds of kernels are then compiled by the
    processes that need them), nor a part that failed after this probe had cached its kernel."""
    p = np.zeros(3)
    before = sum(compiled.hand_frame.stats.cache_misses.values())
    compiled.hand_frame(p, p + 1.0, 1e-6)
    return sum(compiled.hand_frame.stats.cache_misses.values()) == before


def compile_all(timeout: float = 600.0, env: dict | None = None) -> float | None:
    """Compile every kernel in :data:`PARTS`'s processes side by side (environment ``env``, default this
    process's), unless the controllers' kernels are cached already; then load them here. Returns the seconds
    the compile took, or None if nothing was compiled. A part that fails or outlasts ``timeout`` [s] raises,
    with its process's last lines; no part outlives the call."""
    if cached():
        compiled.warm_up()
        return None
    t0 = time.perf_counter()
    logs = [tempfile.TemporaryFile(mode="w+") for _ in PARTS]  # files, not pipes: a chatty part never blocks
    procs = [subprocess.Popen([sys.executable, "-c", part], stdout=subprocess.DEVNULL, stderr=log, env=env)
             for part, log in zip(PARTS, logs)]
    failed = []
    try:
        deadline = time.monotonic() + timeout
        for part, proc, log in zip(PARTS, procs, logs):
            try:
                proc.wait(timeout=max(0.0, deadline - time.monotonic()))
                outcome = f"exited {proc.returncode}"
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
                outcome = f"did not finish within {timeout:g} s"
            if proc.returncode != 0:
                log.seek(0)
                failed.append(f"{part!r} {outcome}: {log.read().strip().splitlines()[-3:]}")
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        for log in logs:
            log.close()
    if failed:
        raise RuntimeError("compiling the kernels failed: " + "; ".join(failed))
    seconds = time.perf_counter() - t0
    compiled.warm_up()
    return seconds
