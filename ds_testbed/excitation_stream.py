"""The excitation stream as a node receives it (`ExcitationStream`): no numpy, no signal
code, so that every node can take it without their import cost."""
from array import array

__all__ = ['ExcitationStream', 'ExcitationGap']


class ExcitationGap(ValueError):
    """A chunk of the excitation stream that does not continue it: the test cannot go on."""


class ExcitationStream:
    """One signal of the excitation stream as a node receives it (the signal generator's
    chunks, `ds_testbed.nodes.signal_generator_node`): `joint` 'shake_table' (its
    accelerations [m/s^2]) or 'amd' (its positions, the reference [m]); a chunk without the
    joint gives zeros. `samples` grows in place; `total` is known once the end (a chunk of no
    points) has come. A chunk that does not start where the stream is, or one after the end,
    raises `ExcitationGap`: every node fails the test on it, none skips a chunk."""

    FIELDS = {'shake_table': 'accelerations', 'amd': 'positions'}

    def __init__(self, joint):
        self.joint, self._field = joint, self.FIELDS[joint]
        self.samples = array('d')
        self.total = None

    def __len__(self):
        return len(self.samples)

    @property
    def complete(self):
        return self.total is not None

    def add(self, start, joint_names, points):
        """The chunk of `points` (each with `positions` and `accelerations`, one per joint of
        `joint_names`) from sample `start` on; no points: the end of the stream."""
        if self.total is not None:
            raise ExcitationGap(f'excitation chunk at sample {start} after the end of the '
                                f'stream ({self.total} samples)')
        if not points:
            self.total = len(self.samples)
            return
        if start != len(self.samples):
            raise ExcitationGap(f'excitation stream has a gap or overlap: chunk starts at '
                                f'sample {start}, expected {len(self.samples)}')
        names = list(joint_names)
        if self.joint in names:
            j, field = names.index(self.joint), self._field
            self.samples.extend(getattr(p, field)[j] for p in points)
        else:
            self.samples.extend(0.0 for _ in points)
