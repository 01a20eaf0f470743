"""Sample clock: t_k = k / fs as integer nanoseconds computed from k (no float accumulation)."""

import numpy as np

__all__ = ['sample_time_ns', 'sample_index', 'stamp_to_ns', 'clock_drift_ppm']

_NS = 1_000_000_000


def sample_time_ns(k, fs):
    """Time of sample k [ns], rounded to the nanosecond from k itself."""
    return int(round(k * _NS / fs))


def sample_index(ns, fs):
    """The sample whose time is `ns` (inverse of `sample_time_ns`)."""
    return int(round(ns * fs / _NS))


def stamp_to_ns(stamp):
    """builtin_interfaces/Time -> ns."""
    return stamp.sec * _NS + stamp.nanosec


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
