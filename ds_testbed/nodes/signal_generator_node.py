"""signal_generator: streams the test's excitations ahead of the plant, in chunks.

Shake-table acceleration (``table.*``: joint ``shake_table``, accelerations) and the AMD
reference (``reference.*``: joint ``amd``, positions) in trajectory_msgs/JointTrajectory
messages of `chunk_samples` points; the header stamp is the time of the chunk's first sample.
It keeps `lead_samples` ahead of the plant's /clock, and marks the end of the stream with a
message without points.
"""
from builtin_interfaces.msg import Duration
from rosgraph_msgs.msg import Clock
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from ..excitation import build_excitation
from .ros_common import (CLOCK, EXCITATION, EXCITATION_QOS, LOOP_QOS, TestbedNode, main_for)
from ..timing import sample_index, sample_time_ns, set_stamp, stamp_to_ns

__all__ = ['SignalGeneratorNode', 'main']


class SignalGeneratorNode(TestbedNode):

    def __init__(self, name='signal_generator', **kwargs):
        super().__init__(name, spec_name='signal_generator', **kwargs)
        self.excitation = self.build(build_excitation)
        self.fs = self.params['fs']
        self.pub = self.create_publisher(JointTrajectory, EXCITATION, EXCITATION_QOS)
        self.create_subscription(Clock, CLOCK, self._on_clock, LOOP_QOS)
        meta = {name: {'samples': len(sig.samples), **_plain(sig.metadata)}
                for name, sig in self.excitation.signals.items()}
        self.publish_config({'signals': meta, 'samples': len(self.excitation)})
        self.next = 0                  # first sample not yet sent
        self.started = False
        self.ended = False
        self._start_timer = self.create_timer(0.05, self._try_start)

    def _try_start(self):
        # the stream is transient local: late subscribers get it from the start
        if self.done or self.started:
            return
        self.started = True
        self._start_timer.cancel()
        self._send_up_to(self.params['lead_samples'])

    def _on_clock(self, msg):
        if self.started and not self.done:
            k = sample_index(stamp_to_ns(msg.clock), self.fs)
            self._send_up_to(k + self.params['lead_samples'])

    def _send_up_to(self, stop):
        n, chunk = len(self.excitation), self.params['chunk_samples']
        table, ref = self.excitation.table, self.excitation.reference
        while self.next < min(stop, n):
            k0, k1 = self.next, min(self.next + chunk, n)
            msg = self.loop_message(JointTrajectory(joint_names=['shake_table', 'amd']))
            set_stamp(msg.header.stamp, sample_time_ns(k0, self.fs))
            msg.points = [JointTrajectoryPoint(
                positions=[0.0, float(ref[k])], accelerations=[float(table[k]), 0.0],
                time_from_start=_duration(sample_time_ns(k, self.fs) -
                                          sample_time_ns(k0, self.fs)))
                for k in range(k0, k1)]
            self.pub.publish(msg)
            self.next = k1
        if self.next >= n and not self.ended:
            self.ended = True
            end = self.loop_message(JointTrajectory(joint_names=['shake_table', 'amd']))
            set_stamp(end.header.stamp, sample_time_ns(n, self.fs))
            self.pub.publish(end)


def _duration(ns):
    d = Duration()
    set_stamp(d, ns)
    return d


def _plain(metadata):
    """Metadata made YAML-friendly: numbers, strings and short lists; long ones summarised."""
    out = {}
    for key, value in metadata.items():
        if hasattr(value, 'tolist'):
            value = value.tolist()
        if isinstance(value, (range, tuple)):
            value = list(value)
        if isinstance(value, list) and len(value) > 16:
            value = f'{len(value)} values from {value[0]} to {value[-1]}'
        elif not isinstance(value, (int, float, str, bool, list, type(None))):
            value = str(value)
        out[key] = value
    return out


def main(args=None):
    return main_for(SignalGeneratorNode, args)
