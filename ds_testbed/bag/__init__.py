"""The bags of a test, without ROS (rosbag2, MCAP storage, through rosbags):

- `writer`: `BagWriter`, the recorder's writer, and the QoS of each topic (`qos_from`);
- `salvage`: a bag whose recorder was killed, made readable again;
- `reader`: a bag read back as a `RunResult` (`read_bag`), its counts (`bag_summary`) and
  sample-clock checks (`check_sample_stamps`, `check_bag`);
- `cdr`: the type store and the fast decoders of the loop messages.
"""
from .cdr import BagError, typestore
from .reader import bag_summary, check_bag, check_sample_stamps, read_bag, read_stamps
from .salvage import SalvageResult, salvage
from .writer import BagWriter, qos_from

__all__ = ['BagError', 'BagWriter', 'SalvageResult', 'salvage', 'read_bag', 'bag_summary',
           'read_stamps', 'check_sample_stamps', 'check_bag', 'qos_from', 'typestore']
