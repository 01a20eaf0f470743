"""Sample clock: t_k = k / fs as integer nanoseconds computed from k (no float accumulation)."""

from array import array

import numpy as np

__all__ = ['sample_time_ns', 'sample_index', 'stamp_ns', 'stamp_to_ns', 'split_ns', 'set_stamp',
           'clock_drift_ppm', 'latency_tail', 'LatencyLog']

_NS = 1_000_000_000


def sample_time_ns(k, fs):
    """Time of sample k [ns], rounded to the nanosecond from k itself."""
    return int(round(k * _NS / fs))


def sample_index(ns, fs):
    """The sample whose time is `ns` (inverse of `sample_time_ns`)."""
    return int(round(ns * fs / _NS))


def stamp_ns(sec, nanosec):
    """The fields of a builtin_interfaces/Time (ints, or int64 arrays of them) -> ns."""
    return sec * _NS + nanosec


def stamp_to_ns(stamp):
    """builtin_interfaces/Time (or a Duration) -> ns."""
    return stamp_ns(int(stamp.sec), int(stamp.nanosec))


def split_ns(ns):
    """ns -> (sec, nanosec) of a builtin_interfaces/Time, nanosec in [0, 1e9)."""
    return divmod(ns, _NS)


def set_stamp(stamp, ns):
    """Set a builtin_interfaces/Time (or Duration) message to `ns`."""
    stamp.sec, stamp.nanosec = split_ns(ns)


def clock_drift_ppm(k, arrival, fs):
    """How much slower the sender's sample clock runs than ours [ppm], from the arrival times
    `arrival` [s, any origin] of samples `k`: how the earliest arrival (the least delayed
    sample) of the last quarter is later than that of the first quarter, over the sender's time
    between them. Robust to stalls of the receiver, which only delay samples; not to a sender
    that falls behind its own clock for a whole quarter (it measures that sender's real rate)."""
    k, arrival = np.asarray(k), np.asarray(arrival, dtype=float)
    late = arrival - k / fs
    q = len(k) // 4
    i, j = np.argmin(late[:q]), len(k) - q + np.argmin(late[-q:])
    return (late[j] - late[i]) / ((k[j] - k[i]) / fs) * 1e6


def latency_tail(seconds):
    """The latency statistics of a wall-clock loop (`seconds`: one per answered frame), as the
    statuses carry them [us]: p50, p99, p99.9 and max, and how many; {} for none."""
    lat = np.asarray(seconds, dtype=float) * 1e6
    if not len(lat):
        return {}
    p50, p99, p999 = np.percentile(lat, [50, 99, 99.9])
    return {'latency_p50_us': f'{p50:.0f}', 'latency_p99_us': f'{p99:.0f}',
            'latency_p999_us': f'{p999:.0f}', 'latency_max_us': f'{lat.max():.0f}',
            'answered': len(lat)}


class LatencyLog:
    """The answer latencies of a wall-clock loop [s], appended by the loop's thread and read by
    the status reports of another without a lock (an array's append and slice are each one
    step under the GIL). A running status reads only the answers since the previous one
    (`recent`: about a second's worth, 0.1 ms of work here): the tail of the whole test is a
    sort of every answer, 2-3 ms at 60 s on the executor thread that also answers the commands,
    so it is taken once, at the end (`whole`)."""

    def __init__(self):
        self._seconds = array('d')
        self._reported = 0

    def append(self, seconds):
        self._seconds.append(seconds)

    def whole(self):
        return latency_tail(self._seconds[:])

    def recent(self):
        n = len(self._seconds)
        window, self._reported = self._seconds[self._reported:n], n
        return latency_tail(window)
