"""The real-time DS filter: a discrete state-space block run once per sample."""
import numpy as np

__all__ = ['DiscreteFilter']


class DiscreteFilter:
    """x[k+1] = A x[k] + B w[k],  u[k] = C x[k] + D w[k]  (SISO, dt = 1/fs).

    ``step(w) -> u`` takes the measured acceleration of sample k and returns the program command
    of the same sample; it equals `scipy.signal.dlsim` of the same model.
    """

    input_names = ('w',)
    output_names = ('u',)

    def __init__(self, sys):
        self._set(sys.A, sys.B, sys.C, np.asarray(sys.D)[0, 0], sys.dt)

    @classmethod
    def from_matrices(cls, A, B, C, D, dt=None):
        """The filter of given matrices (a target loading the coefficients it was sent)."""
        self = cls.__new__(cls)
        self._set(A, B, C, D, dt)
        return self

    def _set(self, A, B, C, D, dt):
        n = len(np.ravel(B))
        self.A = np.array(A, dtype=float).reshape(n, n)
        self.B = np.array(B, dtype=float).ravel()
        self.C = np.array(C, dtype=float).ravel()
        self.D = float(D)
        self.dt = dt
        # one product per sample: [x[k+1]; u[k]] = [[A, B], [C, D]] [x[k]; w[k]]
        self._ABCD = np.block([[self.A, self.B.reshape(n, 1)],
                               [self.C.reshape(1, n), np.full((1, 1), self.D)]])
        self._z = np.zeros(n + 1)
        self._n = n

    @property
    def x(self):
        return self._z[:self._n].copy()

    def reset(self):
        self._z[:] = 0.0

    def step(self, w):
        z = self._z
        z[self._n] = w
        r = self._ABCD @ z
        z[:self._n] = r[:self._n]
        return float(r[self._n])
