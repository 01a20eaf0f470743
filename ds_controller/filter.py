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
        self.A = np.array(sys.A, dtype=float)
        self.B = np.array(sys.B, dtype=float).ravel()
        self.C = np.array(sys.C, dtype=float).ravel()
        self.D = float(np.asarray(sys.D)[0, 0])
        self.dt = sys.dt
        self.x = np.zeros(self.A.shape[0])

    def reset(self):
        self.x = np.zeros(self.A.shape[0])

    def step(self, w):
        u = float(self.C @ self.x) + self.D * w
        self.x = self.A @ self.x + self.B * w
        return u
