"""The wake-up probe counts the stalls it is made to suffer: a SIGSTOP of known length, and busy work that holds
its loop."""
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
    os.kill(probe.proc.pid, signal.SIGSTOP)
    time.sleep(0.3)
    os.kill(probe.proc.pid, signal.SIGCONT)
    time.sleep(0.3)
    figures = probe.stop()
    assert figures is not None
    assert figures["late"] >= 1 and figures["stalls"], figures
    # the stall: the 0.3 s stopped, less up to one period (the wake-up that was due when it stopped may have been
    # a period away); a loaded machine may add others, but none as long
    longest = max(ms for _, ms in figures["stalls"])
    assert 300.0 - PERIOD * 1e3 <= longest <= 600.0, figures
    assert figures["worst_ms"] == pytest.approx(longest, abs=0.1)
    # the ticks it overslept are skipped, not counted as wake-ups: ~0.2 + 0.3 s of them, not 0.8 s
    assert figures["wakeups"] <= (0.2 + 0.3 + 0.2) / PERIOD, figures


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


def test_the_probe_runs_alone_until_a_signal(capsys):
    calls = []

    def fake_measure(running, period=wakeup_probe.PERIOD):
        calls.append(running())
        os.kill(os.getpid(), signal.SIGINT)  # the handler turns it into the loop's end
        calls.append(running())
        return {"wakeups": 0}

    old = {s: signal.getsignal(s) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        wakeup_probe.measure, saved = fake_measure, wakeup_probe.measure
        assert wakeup_probe.main() == 0
    finally:
        wakeup_probe.measure = saved
        for s, h in old.items():
            signal.signal(s, h)
    assert calls == [True, False]
    assert '"wakeups": 0' in capsys.readouterr().out
