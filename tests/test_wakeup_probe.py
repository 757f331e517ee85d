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
    holds = [0.0, 0.0, 0.05, 0.0, 0.0, 0.025, 0.0]  # [s] of work after the 3rd and the 6th wait
    waits = []

    def wait(timeout):
        time.sleep(timeout)
        end = time.monotonic() + (holds[len(waits)] if len(waits) < len(holds) else 0.0)
        waits.append(timeout)
        while time.monotonic() < end:
            pass

    figures = measure(lambda: len(waits) <= len(holds), wait=wait)
    assert figures["wakeups"] >= len(holds)  # (one more if the machine made a tick late enough to skip its wait)
    # each hold makes its wake-up late by the hold (a loaded machine may add late ones of its own, and lengthen
    # these)
    lates = sorted((ms for _, ms in figures["stalls"]), reverse=True)
    assert figures["late"] == len(lates) >= 2, figures
    assert lates[0] >= 50.0 and lates[1] >= 25.0, figures
    assert figures["worst_ms"] == pytest.approx(lates[0], abs=0.1) and lates[1] > LATE * 1e3
    # the ticks held through are skipped, not wake-ups of their own: ~(50 + 25) ms of them
    assert figures["skipped"] >= (0.05 + 0.025) / PERIOD - 2, figures


def test_a_probe_that_is_gone_says_nothing():
    probe = WakeupProbe()
    probe.proc.kill()
    probe.proc.wait()
    assert probe.stop() is None


@pytest.mark.parametrize("how", ["SIGINT", "SIGTERM", "input closed"])
def test_the_probe_ends_on_a_signal_or_when_its_input_closes(how):
    """Alone (Ctrl-C, SIGTERM: its input still open) or beside a run whose process closed the pipe, or died: it
    ends and prints its figures."""
    probe = WakeupProbe()
    assert probe.wait_ready()
    time.sleep(0.1)
    if how == "input closed":
        figures = probe.stop()
    else:
        os.kill(probe.pid, getattr(signal, how))
        probe.proc.wait(timeout=5.0)
        figures = json.loads(probe.proc.stdout.read().strip().splitlines()[-1])
        probe.stop()
    assert probe.proc.returncode == 0
    assert figures["wakeups"] >= 1 and figures["span_s"] >= 0.05 and isinstance(figures["realtime_priority"], bool)
    assert figures["kernel_preemption"] == wakeup_probe.kernel_preemption()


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


def test_the_figures_in_words():
    assert wakeup_probe.machine_line(None) == ""  # the sim clock: no probe
    assert "none measured" in wakeup_probe.machine_line({"wakeups": 0, "late": 0, "worst_ms": None})
    assert wakeup_probe.machine_line({"wakeups": 900, "late": 2, "worst_ms": 18.7}, " (", ")") == \
        " (the machine's own: 2 wake-ups more than 10 ms late, worst 18.7 ms)"
    assert wakeup_probe.machine_line({"wakeups": 9, "late": 0, "worst_ms": 2.1, "kernel_preemption": "none"}) == \
        "; the machine's own: 0 wake-ups more than 10 ms late, worst 2.1 ms, kernel preemption none"


@pytest.mark.parametrize("sched,cmdline,version,model", [
    ("none voluntary (full) lazy\n", "preempt=none", "#1 SMP PREEMPT_DYNAMIC", "full"),  # what runs now wins
    (None, "console=ttyS0 preempt=none quiet", "#1 SMP PREEMPT_DYNAMIC Tue Jan  1", "none"),  # as booted
    (None, "quiet", "#1 SMP PREEMPT_DYNAMIC Tue Jan  1", "dynamic"),
    (None, "quiet", "#1 SMP PREEMPT_RT Thu Mar 6", "rt"),
    (None, "quiet", "#1 SMP PREEMPT Mon Feb 3", "full"),
    (None, "quiet", "#1 SMP Mon Feb 3", "none or voluntary"),
])
def test_the_kernel_s_preemption_is_read_from_what_linux_shows(sched, cmdline, version, model):
    assert wakeup_probe.preemption_model(sched, cmdline, version) == model
