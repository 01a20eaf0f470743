"""Sample-by-sample simulation blocks for the plant models.

A plant block holds its state between samples: ``reset()`` returns the outputs at t = 0, and
``step(u)`` holds the inputs `u` (ordered as `input_names`) constant over one sample period
(zero-order hold, as a DAC does) and returns the outputs at the next sample. Outputs depend on the
state only, so the sensors of sample k are known before the commands of sample k are computed.
"""
import control
import numpy as np

from .params import ParameterError, check_positive

__all__ = ['LinearPlant']


class LinearPlant:
    """Exact zero-order-hold discretisation of a continuous `control.StateSpace` at 1/fs.

    Parameters
    ----------
    sys : control.StateSpace
        Continuous model without direct feedthrough (D = 0).
    fs : float
        Sample rate [Hz].
    """

    def __init__(self, sys, fs):
        fs = check_positive('fs', fs)
        if np.any(np.asarray(sys.D) != 0.0):
            raise ParameterError('sys', sys.name, 'a plant without direct feedthrough (D = 0)')
        disc = control.c2d(sys, 1.0 / fs, 'zoh')
        self.Ad, self.Bd, self.C = (np.array(m, dtype=float) for m in (disc.A, disc.B, disc.C))
        self._AB = np.hstack([self.Ad, self.Bd])          # x[k+1] = [Ad Bd] [x; u]
        self._xu = np.zeros(self._AB.shape[1])
        self.input_names = tuple(sys.input_labels)
        self.output_names = tuple(sys.output_labels)
        self.state_names = tuple(sys.state_labels)
        self.fs = fs
        self.x = np.zeros(self.Ad.shape[0])

    def reset(self, x0=None):
        self.x = np.zeros(self.Ad.shape[0]) if x0 is None else np.array(x0, dtype=float)
        return self.C @ self.x

    def advance(self, u):
        """Integrate one sample with the inputs `u` held; returns the new state."""
        n = len(self.x)
        self._xu[:n] = self.x
        self._xu[n:] = u
        self.x = self._AB @ self._xu
        return self.x

    def step(self, u):
        return self.C @ self.advance(u)
