"""The sample data of a test, wherever it comes from: the in-process runner, a bag
(`bag.read_bag`), the live analyser's frames, the rig model. Plain numpy: a module that
reads a test needs nothing of the blocks that make one (it keeps python-control, scipy.signal and
matplotlib out of the recorder's start-up)."""
import dataclasses

import numpy as np

__all__ = ['RunResult']


@dataclasses.dataclass
class RunResult:
    """Sample data of a test. `frames[k]` is the sensor frame k (columns `channels`),
    `program_command[k]` the command answering it [m]."""

    channels: tuple
    frames: np.ndarray
    program_command: np.ndarray
    fs: float
    status: str        # 'finished', 'tripped' (in process), 'failed' or 'unknown' (bags)
    reason: str
    resolved: dict
    statistics: dict = dataclasses.field(default_factory=dict)   # the master's, from a bag
    trips: tuple = ()  # (node, reason) of every interlock that tripped, whenever it was
    # every node's last end-of-test status (finished, failed or stopped), from a bag
    node_statistics: dict = dataclasses.field(default_factory=dict)

    def channel(self, name):
        return self.frames[:, self.channels.index(name)]

    @property
    def time(self):
        return np.arange(len(self.frames)) / self.fs
