"""Topic names and message types of the graph (ROS-free, shared by the nodes and the bag tools).
"""
import struct

__all__ = ['SENSORS', 'PROGRAM_COMMAND', 'VALVE_COMMAND', 'APPLIED_COMMAND', 'EXCITATION',
           'CONFIG', 'DIAGNOSTICS', 'CLOCK', 'RECORDER_PROGRESS', 'MASTERS', 'END_STATES',
           'TOPIC_TYPES',
           'header_frame_id']

SENSORS = '/testbed/sensors'
PROGRAM_COMMAND = '/testbed/program_command'
VALVE_COMMAND = '/testbed/valve_command'
# the rig's side: the program command the rig reports it applies from each frame's tick on
# [m] (published by the hardware bridge with each frame: the bag's record of what the rig did)
APPLIED_COMMAND = '/testbed/applied_command'
EXCITATION = '/testbed/excitation'
CONFIG = '/testbed/config'
DIAGNOSTICS = '/diagnostics'
CLOCK = '/clock'
# the recorder's progress (std_msgs/UInt64: samples with all three loop topics in the bag): in
# lockstep plant_sim stays within `RECORDER_WINDOW` samples of it. Not recorded itself.
RECORDER_PROGRESS = '/testbed/recorded'
MASTERS = ('plant_sim', 'hardware_bridge')     # the nodes that own the sample clock
END_STATES = ('finished', 'failed', 'stopped')     # the test_state values of a test's end

TOPIC_TYPES = {
    SENSORS: 'sensor_msgs/msg/JointState',
    PROGRAM_COMMAND: 'sensor_msgs/msg/JointState',
    VALVE_COMMAND: 'sensor_msgs/msg/JointState',
    APPLIED_COMMAND: 'sensor_msgs/msg/JointState',
    EXCITATION: 'trajectory_msgs/msg/JointTrajectory',
    CONFIG: 'std_msgs/msg/String',
    DIAGNOSTICS: 'diagnostic_msgs/msg/DiagnosticArray',
    CLOCK: 'rosgraph_msgs/msg/Clock',
}


def header_frame_id(raw):
    """header.frame_id of a message with a Header, from its little-endian CDR bytes: the run id
    of a loop message (docs/ros_notes.md section 7)."""
    (n,) = struct.unpack_from('<I', raw, 12)
    return bytes(raw[16:15 + n]).decode(errors='replace') if n else ''
