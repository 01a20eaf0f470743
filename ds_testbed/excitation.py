"""The open-loop excitation of a test (``table.*``, ``reference.*``) built from its signal
descriptions (`ds_testbed.signals`); needs no plant model, so the signal generator node starts
without one. As the nodes receive it, chunk by chunk: `ds_testbed.excitation_stream`.
"""
import dataclasses

import numpy as np

from ds_sim.params import ParameterError
from .signals import build_signal

__all__ = ['Excitation', 'build_excitation']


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
