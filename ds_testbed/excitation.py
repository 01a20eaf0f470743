"""The open-loop excitation of a test (``table.*``, ``reference.*``) built from its signal
descriptions (`ds_testbed.signals`); needs no plant model, so the signal generator node starts
without one; and one signal of it as the nodes receive it, chunk by chunk (`ExcitationStream`).
"""
import dataclasses
from array import array

import numpy as np

from ds_sim.params import ParameterError
from .signals import build_signal

__all__ = ['Excitation', 'build_excitation', 'ExcitationStream', 'ExcitationGap']


@dataclasses.dataclass
class Excitation:
    """The open-loop streams of a test, sample-aligned: shake-table acceleration [m/s^2] and
    AMD reference displacement [m]; the shorter is padded with zeros."""

    table: np.ndarray
    reference: np.ndarray
    fs: float
    signals: dict

    def __len__(self):
        return len(self.table)


def build_excitation(params, groups):
    """Excitation from the ``table.*`` and ``reference.*`` signal descriptions."""
    fs = params['fs']
    signals = {}
    for name in ('table', 'reference'):
        desc = dict(groups.get(name, {}))
        if desc and desc.get('type', 'none') != 'none':
            desc.setdefault('fs', fs)
            if desc['fs'] != fs:
                raise ParameterError(f'{name}.fs', desc['fs'], f'equal to fs = {fs}')
            signals[name] = build_signal(desc, prefix=name)
    if not signals:
        raise ParameterError('table.type', None, "an excitation: 'table.type' and/or "
                             "'reference.type' set to a signal type")
    n = max(len(s.samples) for s in signals.values())
    arrays = {}
    for name in ('table', 'reference'):
        arrays[name] = np.zeros(n)
        if name in signals:
            arrays[name][:len(signals[name].samples)] = signals[name].samples
    return Excitation(arrays['table'], arrays['reference'], fs, signals)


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
