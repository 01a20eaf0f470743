"""The master's clock (`ds_testbed.master_clock`), without ROS: the start gate, the miss
counter, the run timer, the tick schedule."""
import pytest

from ds_testbed.master_clock import MissCounter, RunTimer, StartGate, TickClock


def test_the_gate_opens_only_after_the_graph_stayed_ready_for_the_settling_time():
    gate = StartGate(settle=0.3, timeout=10.0, opened=0.0)
    assert [gate.poll(True, t) for t in (1.0, 1.2)] == ['wait', 'wait']
    assert gate.poll(False, 1.25) == 'wait'          # a break starts the settling again
    assert [gate.poll(True, t) for t in (1.3, 1.5, 1.6)] == ['wait', 'wait', 'start']


def test_the_gate_times_out_only_while_not_ready():
    gate = StartGate(settle=0.3, timeout=10.0, opened=0.0)
    assert gate.poll(False, 9.9) == 'wait' and gate.poll(False, 10.1) == 'timeout'
    assert gate.poll(True, 10.2) == 'wait'           # ready late: it still settles and starts
    assert gate.poll(True, 10.5) == 'start'


def test_the_timeout_names_what_never_came():
    assert StartGate.timeout_reason(60, ['ds_controller']) == (
        "the graph did not come up within 60 s (start_timeout); no config from: "
        "['ds_controller']")
    assert 'none missing, subscriptions incomplete' in StartGate.timeout_reason(60, [])


def test_max_missed_in_a_row_ends_the_test_and_a_fresh_command_resets_the_row():
    misses = MissCounter(max_missed=3)
    assert [misses.tick(f) for f in (False, False, True, False, False)] == [False] * 5
    assert (misses.missed, misses.in_row) == (4, 2)
    assert misses.tick(False) and misses.in_row == 3 and misses.missed == 5


def test_the_real_time_factor_is_samples_over_the_elapsed_time(monkeypatch):
    now = iter([100.0, 102.0])
    monkeypatch.setattr('ds_testbed.master_clock.time.monotonic', lambda: next(now))
    timer = RunTimer()
    assert timer.statistics(10, 1024.0) == {}
    timer.start()
    timer.finish()
    assert timer.statistics(4096, 1024.0) == {'real_time_factor': '2.000'}


def test_the_ticks_are_whole_periods_from_the_start_and_a_late_one_is_not_waited_for(
        monkeypatch):
    slept, now = [], [10.0]
    monkeypatch.setattr('ds_testbed.master_clock.time.perf_counter', lambda: now[0])
    monkeypatch.setattr('ds_testbed.master_clock.time.sleep', slept.append)
    clock = TickClock(1000.0, drift_ppm=100.0)
    clock.begin()
    assert clock.until(5) == pytest.approx(5 * 1.0001e-3)
    clock.wait(5)
    now[0] = 10.01
    assert clock.until(3) < 0
    clock.wait(3)                                     # past: no sleep
    assert slept == [pytest.approx(5 * 1.0001e-3)]
