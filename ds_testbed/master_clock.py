"""The master's clock, without ROS: what plant_sim and the hardware bridge (the two masters of
a test, `ds_testbed.topics.MASTERS`) and the DAQ emulator's tick share.

- `StartGate`: when the master sends frame 0 (or START): once the graph has been ready for a
  settling time, or a failure once it has not come up within ``start_timeout``;
- `TickClock`: the wall-clock ticks at fs (plant_sim on ``clock: wall``, the emulated rig),
  each from the start time and its index, never accumulated; `hold_collector` for the loops
  that run on it;
- `MissCounter`: ticks without a fresh command, and ``max_missed`` of them in a row;
- `RunTimer`: the real-time factor of a run, samples over elapsed wall time.

The latency statistics are `ds_testbed.timing.LatencyLog`.
"""
import gc
import sys
import time

__all__ = ['StartGate', 'TickClock', 'MissCounter', 'RunTimer', 'hold_collector']


class StartGate:
    """``poll(ready, now) -> 'start' | 'wait' | 'timeout'`` [s, monotonic].

    'start' once `ready` has held for `settle` s without a break (a writer can see its reader
    matched before the reader has matched the writer: frames sent at once would be lost);
    'timeout' while not ready `timeout` s after `opened` (the node's start-up, or its
    activation)."""

    def __init__(self, settle, timeout, opened):
        self.settle, self.timeout, self.opened = settle, timeout, opened
        self._ready_since = None

    def poll(self, ready, now):
        if not ready:
            self._ready_since = None
            return 'timeout' if now - self.opened > self.timeout else 'wait'
        if self._ready_since is None:
            self._ready_since = now
        return 'start' if now - self._ready_since >= self.settle else 'wait'

    @staticmethod
    def timeout_reason(timeout, missing):
        """The failure of a graph that did not come up: `missing`, the peers whose config
        never came."""
        return (f'the graph did not come up within {timeout:g} s (start_timeout); no config '
                f"from: {missing or 'none missing, subscriptions incomplete'}")


class TickClock:
    """Tick k at `start` + k periods [perf_counter s]; `drift_ppm` > 0 makes the period
    longer (an emulated rig whose clock runs slow)."""

    def __init__(self, fs, drift_ppm=0.0):
        self.period = (1.0 + drift_ppm * 1e-6) / fs
        self.start = None

    def begin(self):
        self.start = time.perf_counter()

    def until(self, k):
        """Seconds from now to tick k (negative once it is past)."""
        return self.start + k * self.period - time.perf_counter()

    def wait(self, k):
        """Sleep until tick k (at once if it is past: a late tick is not skipped)."""
        delay = self.until(k)
        if delay > 0:
            time.sleep(delay)


def hold_collector():
    """For a wall-clock loop: no garbage-collector pauses until `gc.enable()` (the loops make
    no reference cycles; what exists now is frozen out of the collector's reach), and the GIL
    handed to another thread within 0.1 ms, not the default 5 ms."""
    gc.collect()
    gc.freeze()
    gc.disable()
    sys.setswitchinterval(1e-4)


class MissCounter:
    """Ticks without a fresh command: `missed` in all, `in_row` now. ``tick(fresh)`` is True
    when `max_missed` ticks in a row have missed: the test must end."""

    def __init__(self, max_missed):
        self.max_missed = max_missed
        self.missed = self.in_row = 0

    def tick(self, fresh):
        if fresh:
            self.in_row = 0
            return False
        self.missed += 1
        self.in_row += 1
        return self.in_row >= self.max_missed


class RunTimer:
    """When a run started and ended [monotonic s], and its real-time factor."""

    def __init__(self):
        self.started_at = self.finished_at = None

    def start(self):
        self.started_at, self.finished_at = time.monotonic(), None

    def finish(self):
        self.finished_at = time.monotonic()

    def statistics(self, samples, fs):
        """{'real_time_factor': samples / fs over the elapsed time} once started, else {}."""
        if self.started_at is None:
            return {}
        elapsed = (self.finished_at or time.monotonic()) - self.started_at
        return {'real_time_factor': f'{samples / fs / elapsed:.3f}'}
