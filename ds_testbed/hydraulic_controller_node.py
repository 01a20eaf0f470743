"""hydraulic_controller: the MTS 458 emulation (eq. 3.12, valve saturated) as a ROS 2 node.

Per sample k it needs the sensor frame k (LVDT, dP) and the program command k; it answers with
valve_command(k). Frames or commands out of order fail the test.
"""
import math

from sensor_msgs.msg import JointState

from .frame import Loop
from .ros_common import (LOOP_QOS, PROGRAM_COMMAND, SENSORS, VALVE_COMMAND,
                         LoopController, main_for, set_stamp)
from .testbed_file import build_hydraulic
from .timing import sample_index, sample_time_ns, stamp_to_ns

__all__ = ['HydraulicControllerNode', 'main']


class HydraulicControllerNode(LoopController):

    def __init__(self, name='hydraulic_controller', **kwargs):
        super().__init__(name, spec_name='hydraulic_controller', **kwargs)
        self.block = self.build(build_hydraulic)
        self.pub = self.create_publisher(JointState, VALVE_COMMAND, LOOP_QOS)
        self.create_loop_subscription(JointState, SENSORS, self._on_frame, LOOP_QOS)
        self.create_loop_subscription(JointState, PROGRAM_COMMAND, self._on_command, LOOP_QOS)
        self._msg = self.loop_message(JointState(name=['amd_servovalve']))
        self.loop = None
        self._frame = None          # (k, lvdt, dp)
        self._command = None        # (k, u)
        g = self.block.gains
        self.publish_config({'gains_si': {'ke_v_per_m': g.ke, 'kp_v_per_pa': g.kp}})
        self.start_watchdog('sensor frame')
        self.announce_ready(self.pub, 1)              # plant_sim (+ recorder)

    def _on_frame(self, msg):
        if self.done:
            return
        k = self.frame_sample(msg, pending=self._frame[0] if self._frame else None)
        if k is None:
            return
        if self.loop is None:
            self.loop = Loop(msg.name)
        if self._command is not None and self._command[0] != k:
            self._command = None                      # its frame was skipped (wall clock)
        self._frame = (k, self.loop.lvdt(msg.position), self.loop.delta_p(msg.position))
        self.feed_watchdog()
        self._answer()

    def _on_command(self, msg):
        if self.done:
            return
        k = sample_index(stamp_to_ns(msg.header.stamp), self.fs)
        if self.wall and k < self.expected:
            return                                    # stale: its frame was skipped
        if k != self.expected or len(msg.position) != 1 or not math.isfinite(msg.position[0]):
            self.fail(f'program command {list(msg.position)} for sample {k}: expected one '
                      f'finite value for sample {self.expected}')
            return
        self._command = (k, msg.position[0])
        self._answer()

    def _answer(self):
        if self._frame is None or self._command is None or \
                self._frame[0] != self._command[0]:
            return
        k, lvdt, dp = self._frame
        uv = self.block.step(self._command[1], lvdt, 0.0, dp)
        set_stamp(self._msg.header.stamp, sample_time_ns(k, self.fs))
        self._msg.position = [uv]
        self.pub.publish(self._msg)
        self.expected = k + 1
        self._frame = self._command = None

    def statistics(self):
        return {'saturated_samples': self.block.saturated, 'skipped_samples': self.skipped}


def main(args=None):
    return main_for(HydraulicControllerNode, args)
