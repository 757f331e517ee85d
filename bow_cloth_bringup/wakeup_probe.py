"""The machine's own scheduling delay beside a wall-clock run (``bow-cloth run --real-time``, ``bow-cloth rehearse``).

A process of its own wakes every :data:`PERIOD` at SCHED_FIFO :data:`PRIORITY` where allowed, above every thread of
the graph, and counts how late it woke. The graph's 100 Hz loops count a tick more than 10 ms late as a deadline
miss. A miss while the probe woke on time was the graph's own (its threads contending for the cores); a stall the
probe saw too was the machine's (the kernel's or the hypervisor's), which no priority within the graph avoids.
Beside them the kernel's preemption model (:func:`kernel_preemption`): without kernel preemption a thread at any
real-time priority that wakes waits until the task on its CPU leaves the kernel, however low that task's priority.

Run alone, ``python -m bow_cloth_bringup.wakeup_probe`` wakes until its standard input closes, SIGTERM or SIGINT,
then prints its figures as one JSON line.
"""
from __future__ import annotations

import json
import os
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

PERIOD = 0.005  # [s] 200 wake-ups a second: ~1 % of a core
LATE = 0.010  # [s] late as a missed control deadline is
PRIORITY = 20  # above the graph's SCHED_FIFO 10-12 and its camera's 5
MAX_STALLS = 50  # stalls listed with their times; every one is counted
READY = "wakeup probe: waking"  # its first line, once the loop begins


def measure(running, period: float = PERIOD, wait=time.sleep) -> dict:
    """Wake every ``period`` [s] while ``running()`` is true, waiting with ``wait(seconds)`` (which may return
    early to stop). Returns ``wakeups``, ``late`` (woke more than :data:`LATE` after its time), ``worst_ms``,
    ``p99_ms``, ``skipped`` (ticks slept through: a late wake-up skips them, so one stall counts once), ``span_s``
    (from the loop's start, a period before its first tick, to just after its last wake-up [s]) and ``stalls``:
    [[s since the start, ms late], ...] of the first :data:`MAX_STALLS` late ones."""
    t0 = time.monotonic()
    k, skipped, lateness, stalls = 0, 0, [], []
    while running():
        k += 1
        target = t0 + k * period
        now = time.monotonic()
        if target > now:
            wait(target - now)
        if not running():  # told to stop while waiting: no wake-up to count
            break
        late = time.monotonic() - target
        lateness.append(late)
        if late > LATE and len(stalls) < MAX_STALLS:
            stalls.append([round(target - t0, 3), round(late * 1e3, 1)])
        overslept = max(0, int(late // period))
        k, skipped = k + overslept, skipped + overslept
    span = time.monotonic() - t0
    lateness.sort()
    n = len(lateness)
    return {"wakeups": n, "late": sum(1 for x in lateness if x > LATE), "skipped": skipped,
            "worst_ms": round(lateness[-1] * 1e3, 2) if n else None,
            "p99_ms": round(lateness[min(n - 1, int(0.99 * n))] * 1e3, 2) if n else None,
            "span_s": round(span, 3), "stalls": stalls}


def preemption_model(sched_preempt: str | None, cmdline: str, version: str) -> str:
    """The kernel's preemption model from what Linux shows of it: the scheduler's ``preempt`` file in debugfs
    (``none voluntary (full) lazy``: the chosen one in brackets), else a ``preempt=`` boot argument, else the build
    (``uname -v``): ``rt``, ``full``, ``voluntary``, ``none``, ``lazy``, ``dynamic`` (chosen at boot, default) or
    ``none or voluntary`` (a build without PREEMPT)."""
    if sched_preempt and "(" in sched_preempt:
        return sched_preempt.split("(", 1)[1].split(")", 1)[0]
    if "PREEMPT_RT" in version.split():
        return "rt"
    for arg in cmdline.split():
        if arg.startswith("preempt="):
            return arg.split("=", 1)[1]
    words = version.split()
    if "PREEMPT_DYNAMIC" in words:
        return "dynamic"
    return "full" if "PREEMPT" in words else "none or voluntary"


def kernel_preemption() -> str:
    """:func:`preemption_model` of this machine's kernel."""
    def read(path):
        try:
            return Path(path).read_text()
        except OSError:  # not mounted, or not allowed
            return None
    return preemption_model(read("/sys/kernel/debug/sched/preempt"), read("/proc/cmdline") or "",
                            read("/proc/sys/kernel/version") or "")


def _set_priority() -> bool:
    """SCHED_FIFO :data:`PRIORITY` for the calling thread (the probe has no other), not passed on to any process it
    starts; False where not allowed (the figures then include the probe's own waits behind normal-priority work)."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO | os.SCHED_RESET_ON_FORK, os.sched_param(PRIORITY))
        return True
    except OSError:
        return False


def main() -> int:
    realtime = _set_priority()
    stop = []  # a plain list: a signal handler may append while the loop reads it
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda signum, _frame: stop.append(signum))

    def wait(timeout: float) -> None:
        """Sleep, but end on the standard input's end: the parent closed the pipe, or died (a probe never outlives
        its run); anything read from it is ignored."""
        readable, _, _ = select.select([sys.stdin], [], [], timeout)
        if readable and not os.read(sys.stdin.fileno(), 4096):
            stop.append("eof")

    print(READY, flush=True)
    print(json.dumps({**measure(lambda: not stop, wait=wait), "realtime_priority": realtime,
                      "kernel_preemption": kernel_preemption()}), flush=True)
    return 0


def machine_line(figures: dict | None, before: str = "; ", after: str = "") -> str:
    """The probe's figures in words for a run's last line (empty without them: the sim clock)."""
    if not figures:
        return ""
    if not figures["wakeups"]:
        return f"{before}the machine's own wake-ups: none measured{after}"
    kernel = figures.get("kernel_preemption")
    return (f"{before}the machine's own: {figures['late']} wake-ups more than {LATE * 1e3:g} ms late, worst "
            f"{figures['worst_ms']} ms" + (f", kernel preemption {kernel}" if kernel else "") + after)


class WakeupProbe:
    """The probe in a child process (off this process's GIL); :meth:`stop` ends it and returns its figures.
    ``log``: where its standard error goes (None: discarded)."""

    def __init__(self, log: Path | None = None):
        err = open(log, "w") if log is not None else subprocess.DEVNULL  # the child keeps its own copy
        try:
            self.proc = subprocess.Popen([sys.executable, "-m", "bow_cloth_bringup.wakeup_probe"],
                                         stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=err, text=True)
        finally:
            if log is not None:
                err.close()

    @property
    def pid(self) -> int:
        return self.proc.pid

    def wait_ready(self) -> bool:
        """Block until the probe's loop runs (its first line); False if it exited first."""
        return self.proc.stdout.readline().strip() == READY

    def stop(self, timeout: float = 5.0) -> dict | None:
        """The figures since the loop began (``wakeups`` 0 if it had not yet); None if the probe died or did not
        answer within ``timeout`` [s]. Closing its input ends it, however far its start-up had got."""
        try:
            self.proc.stdin.close()
        except OSError:  # it is gone already
            pass
        try:  # its output (~2 KB) fits the pipe: it never blocks writing while this waits
            self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        out = self.proc.stdout.read()  # through the file object: what wait_ready buffered is not lost
        self.proc.stdout.close()
        lines = [line for line in out.splitlines() if line.startswith("{")]
        return json.loads(lines[-1]) if lines and self.proc.returncode == 0 else None


if __name__ == "__main__":
    sys.exit(main())
