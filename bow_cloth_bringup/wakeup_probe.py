"""The machine's own scheduling delay beside a wall-clock run (``bow-cloth run --real-time``, ``bow-cloth rehearse``).

A process of its own wakes every :data:`PERIOD` at SCHED_FIFO :data:`PRIORITY`, above every thread of the graph,
and counts how late it woke. The graph's 100 Hz loops count a tick more than 10 ms late as a deadline miss. A miss
while the probe woke on time was the graph's own (its threads contending for the cores); a stall the probe saw too
was the machine's (the kernel's or the hypervisor's), which no priority within the graph avoids.

Run alone, ``python -m bow_cloth_bringup.wakeup_probe`` wakes until SIGTERM or SIGINT, then prints its figures as
one JSON line.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

PERIOD = 0.005  # [s] 200 wake-ups a second: ~1 % of a core
LATE = 0.010  # [s] late as a missed control deadline is
PRIORITY = 20  # above the graph's SCHED_FIFO 10 and its camera's 5
MAX_STALLS = 50  # stalls listed with their times; every one is counted
READY = "wakeup probe: waking"  # its first line, once the loop begins


def measure(running, period: float = PERIOD) -> dict:
    """Wake every ``period`` [s] while ``running()`` is true; returns ``wakeups``, ``late`` (woke more than
    :data:`LATE` after its time), ``worst_ms``, ``p99_ms`` and ``stalls``: [[s since the start, ms late], ...] of
    the first :data:`MAX_STALLS` late ones. A late wake-up skips the ticks it overslept, so one stall counts once."""
    t0 = time.monotonic()
    k, lateness, stalls = 0, [], []
    while running():
        k += 1
        target = t0 + k * period
        now = time.monotonic()
        if target > now:
            time.sleep(target - now)
        late = time.monotonic() - target
        lateness.append(late)
        if late > LATE and len(stalls) < MAX_STALLS:
            stalls.append([round(target - t0, 3), round(late * 1e3, 1)])
        k += int(late // period)  # the ticks overslept are not wake-ups of their own
    lateness.sort()
    n = len(lateness)
    return {"wakeups": n, "late": sum(1 for x in lateness if x > LATE),
            "worst_ms": round(lateness[-1] * 1e3, 2) if n else None,
            "p99_ms": round(lateness[min(n - 1, int(0.99 * n))] * 1e3, 2) if n else None, "stalls": stalls}


def _set_priority() -> bool:
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(PRIORITY))
        return True
    except (PermissionError, OSError):  # not allowed here: the figures then include the probe's own waits
        return False


def main() -> int:
    stop = []
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.append(True))
    realtime = _set_priority()
    print(READY, flush=True)
    print(json.dumps({**measure(lambda: not stop), "realtime_priority": realtime}), flush=True)
    return 0


class WakeupProbe:
    """The probe in a child process (off this process's GIL): :meth:`stop` ends it and returns its figures."""

    def __init__(self):
        self.proc = subprocess.Popen([sys.executable, "-m", "bow_cloth_bringup.wakeup_probe"],
                                     stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)

    def wait_ready(self) -> bool:
        """Block until the probe's loop runs (its first line); False if it exited first."""
        return self.proc.stdout.readline().strip() == READY

    def stop(self, timeout: float = 5.0) -> dict | None:
        """The figures since the start (None if the probe died or did not answer within ``timeout`` [s])."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            out, _ = self.proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.communicate()
            return None
        lines = [line for line in out.splitlines() if line.startswith("{")]
        return json.loads(lines[-1]) if lines else None


if __name__ == "__main__":
    sys.exit(main())
