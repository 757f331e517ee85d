"""The wake-up probe counts the stalls it is made to suffer (a SIGSTOP of known length, busy work that holds its
loop), ends however it is told to, and keeps its priority to itself."""
import json
import os
import signal
import time

import pytest

from bow_cloth_bringup import wakeup_probe
from bow_cloth_bringup.wakeup_probe import LATE, PERIOD, WakeupProbe, measure


def test_a_stopped_probe_counts_the_stall_once_with_its_length():
    probe = WakeupProbe()
    assert probe.wait_ready()
    time.sleep(0.2)
    os.kill(probe.pid, signal.SIGSTOP)
    time.sleep(0.3)
    os.kill(probe.pid, signal.SIGCONT)
    time.sleep(0.3)
    figures = probe.stop()
    assert figures is not None
    assert figures["late"] >= 1 and figures["stalls"], figures
    # the stall: at least the 0.3 s stopped, less the one period that may have been left of its tick (a loaded
    # machine may add late wake-ups of its own, and lengthen this one)
    longest = max(ms for _, ms in figures["stalls"])
    assert 300.0 - PERIOD * 1e3 <= longest <= 300.0 + 300.0, figures
    assert figures["worst_ms"] == pytest.approx(longest, abs=0.1)
    # the ticks it slept through are skipped, not wake-ups: every tick of its span is one or the other
    ticks = figures["span_s"] / PERIOD
    assert figures["skipped"] >= 0.3 / PERIOD - 2 and abs(figures["wakeups"] + figures["skipped"] - ticks) <= 2


def test_a_loop_held_busy_is_late_by_the_hold():
    holds = iter([0.0, 0.0, 0.05, 0.0, 0.0, 0.025, 0.0])  # [s] of work done in the loop's condition

    def running():
        hold = next(holds, None)
        if hold is None:
            return False
        end = time.monotonic() + hold
        while time.monotonic() < end:
            pass
        return True

    figures = measure(running)
    assert figures["wakeups"] == 7
    # each hold makes the next wake-up late by the hold less what was left of its period (a loaded machine may
    # add late ones of its own, and lengthen these)
    lates = sorted((ms for _, ms in figures["stalls"]), reverse=True)
    assert figures["late"] == len(lates) >= 2, figures
    assert lates[0] >= 50.0 - PERIOD * 1e3 - 1.0 and lates[1] >= 25.0 - PERIOD * 1e3 - 1.0, figures
    assert figures["worst_ms"] == pytest.approx(lates[0], abs=0.1) and lates[1] > LATE * 1e3


def test_a_probe_that_is_gone_says_nothing():
    probe = WakeupProbe()
    probe.proc.kill()
    probe.proc.wait()
    assert probe.stop() is None


@pytest.mark.parametrize("how", ["sigint", "input closed"])
def test_the_probe_ends_on_a_signal_or_when_its_input_closes(how):
    """Alone (Ctrl-C, SIGTERM) or beside a run whose process closed the pipe, or died: it prints its figures."""
    probe = WakeupProbe()
    assert probe.wait_ready()
    time.sleep(0.1)
    if how == "sigint":
        os.kill(probe.pid, signal.SIGINT)
        out, _ = probe.proc.communicate(timeout=5.0)
        figures = json.loads(out.strip().splitlines()[-1])
    else:
        figures = probe.stop()
    assert probe.proc.returncode == 0
    assert figures["wakeups"] >= 1 and figures["span_s"] >= 0.1 and isinstance(figures["realtime_priority"], bool)


def test_a_probe_stopped_during_its_start_up_still_answers():
    figures = WakeupProbe().stop()  # before its interpreter has even started, as a run that ends at once
    assert figures is not None and figures["wakeups"] >= 0


def test_the_probe_s_priority_is_not_inherited():
    """It is at SCHED_FIFO where allowed, with what it would start reset to normal, and this process untouched."""
    probe = WakeupProbe()
    assert probe.wait_ready()
    try:
        if os.sched_getscheduler(probe.pid) & ~getattr(os, "SCHED_RESET_ON_FORK", 0) != os.SCHED_FIFO:
            pytest.skip("SCHED_FIFO not allowed here")
        assert os.sched_getparam(probe.pid).sched_priority == wakeup_probe.PRIORITY
        assert os.sched_getscheduler(probe.pid) & os.SCHED_RESET_ON_FORK
    finally:
        probe.stop()
    assert os.sched_getscheduler(0) == os.SCHED_OTHER
