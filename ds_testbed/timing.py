"""Sample clock: t_k = k / fs as integer nanoseconds computed from k (no float accumulation)."""

__all__ = ['sample_time_ns', 'sample_index', 'stamp_to_ns']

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
