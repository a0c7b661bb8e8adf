"""ThreadGovernor (ptdrl/threads.py) on scripted clocks: the thread count it picks from the busy
time of the cores and of this process, against the rule worked out by hand."""

from __future__ import annotations

import pytest
import torch

from ptdrl import threads as governor_module
from ptdrl.threads import ThreadGovernor

TICKS = 100  # clock ticks per second in the script below


@pytest.fixture
def scripted(monkeypatch):
    """A clock and tick counters the test moves by hand: ``step(seconds, others, own)`` lets
    ``seconds`` pass with other processes using ``others`` cores and this one ``own``."""
    state = {"t": 0.0, "busy": 0, "own": 0}
    monkeypatch.setattr(governor_module, "_TICKS_PER_S", TICKS)
    monkeypatch.setattr(governor_module, "_cores", lambda: [0, 1])
    monkeypatch.setattr(governor_module.time, "monotonic", lambda: state["t"])
    monkeypatch.setattr(governor_module, "_busy_ticks", lambda cores, count_nice: state["busy"])
    monkeypatch.setattr(governor_module, "_own_ticks", lambda: state["own"])

    def step(seconds: float, others: float, own: float) -> None:
        state["t"] += seconds
        state["own"] += round(own * seconds * TICKS)
        state["busy"] += round((others + own) * seconds * TICKS)

    threads = torch.get_num_threads()
    yield step
    torch.set_num_threads(threads)


def test_threads_give_way_to_a_busy_core_and_come_back_after_two_idle_windows(scripted):
    gov = ThreadGovernor(2, interval_s=2.0)
    assert gov.threads == 2 and torch.get_num_threads() == 2
    scripted(1.0, others=1.0, own=1.0)
    assert gov.update() == 2  # (the window has not ended: 1 s of 2)
    scripted(1.0, others=1.0, own=1.0)
    assert gov.update() == 1 and torch.get_num_threads() == 1  # 2 cores - 1.0 busy: at once
    scripted(2.0, others=0.6, own=1.0)  # 2 - 0.6 = 1.4 -> 1
    assert gov.update() == 1
    scripted(2.0, others=0.0, own=1.0)  # 2 - 0 = 2: a first vote to raise
    assert gov.update() == 1
    scripted(2.0, others=0.3, own=1.0)  # 2 - 0.3 = 1.7 -> 2: the second vote
    assert gov.update() == 2 and torch.get_num_threads() == 2
    scripted(2.0, others=0.0, own=2.0)  # own work never counts against it
    assert gov.update() == 2


def test_a_raise_needs_two_windows_in_a_row(scripted):
    gov = ThreadGovernor(2, interval_s=1.0)
    scripted(1.0, others=1.0, own=1.0)
    assert gov.update() == 1
    scripted(1.0, others=0.0, own=1.0)  # vote
    assert gov.update() == 1
    scripted(1.0, others=1.0, own=1.0)  # the load is back: the vote is dropped
    assert gov.update() == 1
    scripted(1.0, others=0.0, own=1.0)  # a first vote again
    assert gov.update() == 1


def test_without_proc_it_keeps_the_maximum(monkeypatch):
    monkeypatch.setattr(governor_module, "_busy_ticks", lambda cores, count_nice: None)
    threads = torch.get_num_threads()
    try:
        gov = ThreadGovernor(2, interval_s=1e-9)
        assert gov.update() == 2
    finally:
        torch.set_num_threads(threads)
    with pytest.raises(ValueError, match="max_threads"):
        ThreadGovernor(0)


def test_the_real_counters_read_this_machine():
    """On Linux the counters exist and do not run backwards."""
    cores = governor_module._cores()
    b0, o0 = governor_module._busy_ticks(cores, False), governor_module._own_ticks()
    if b0 is None or o0 is None:
        pytest.skip("no /proc")
    x = 0
    for i in range(3_000_000):  # some CPU time of this process
        x += i
    b1, o1 = governor_module._busy_ticks(cores, False), governor_module._own_ticks()
    assert o1 >= o0 and b1 >= b0 and x > 0


STAT = """cpu  300 70 60 2000 40 10 10 5 0 0
cpu0 100 50 30 1000 20 5 5 3 0 0
cpu1 200 20 30 1000 20 5 5 2 0 0
intr 12345 1 2
"""


@pytest.mark.parametrize(
    ("cores", "count_nice", "busy"),
    [
        ([0], True, 100 + 50 + 30 + 5 + 5 + 3),  # user nice system irq softirq steal
        ([0], False, 100 + 30 + 5 + 5 + 3),
        ([0, 1], False, (100 + 30 + 5 + 5 + 3) + (200 + 30 + 5 + 5 + 2)),
        ([1], True, 200 + 20 + 30 + 5 + 5 + 2),
    ],
)
def test_busy_ticks_leave_out_idle_and_iowait_and_nice_unless_asked(cores, count_nice, busy):
    assert governor_module.busy_ticks_of(STAT, cores, count_nice) == busy


def test_a_process_at_nice_0_does_not_count_niced_ones(monkeypatch):
    threads = torch.get_num_threads()
    try:
        for nice, counted in ((0, False), (5, True)):
            monkeypatch.setattr(governor_module, "_own_nice", lambda nice=nice: nice)
            assert ThreadGovernor(2).count_nice is counted
    finally:
        torch.set_num_threads(threads)
