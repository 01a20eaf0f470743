"""The shake-table extension's rotation: the PS base inputs a_g and alpha_g of eq. 3.15a
(Fig. 3.20) from the table's acceleration (sections 3.5.3-3.5.4).

The locked-AMD test of 3.5.3 shows an extra peak near 45 Hz in the a_g -> PS and proof-mass
accelerations (Fig. 3.42) that the model with alpha_g = 0 lacks. The paper traces it to a
rotation of the table extension, estimated as (extension acceleration - table acceleration) /
height (Fig. 3.46), and reproduces the measured accelerations with eq. 3.15a driven by that
alpha_g (Fig. 3.47); the same rotation explains the high-frequency discrepancy of Fig. 3.52
(3.5.4). It gives no model of the rotation and none of its parameters. This block is one: the
extension with what it carries rocks as a rigid body about a horizontal axis on the table
platform, normal to the shaking, on a rotational spring and dashpot (a mode of frequency
omega_e = 2 pi f_e and damping ratio zeta_e), driven through its inertia by the platform's
horizontal acceleration a_t:

    theta'' + 2 zeta_e omega_e theta' + omega_e^2 theta = a_t / r,     alpha_g = theta''
    a_g = a_t - H alpha_g

r = J_O / (m d) [m] is the height of the body's centre of percussion above the axis (J_O its
moment of inertia about the axis, m its mass, d the height of its centre of mass): above f_e,
alpha_g -> a_t / r. H [m] is the height of the PS base above the axis, where a_g is measured
(the accelerometer "exactly at the base of the PS", Fig. 3.46d); a_g - a_t = -H alpha_g is the
paper's estimate of the rotation. theta has the sense of eq. 3.15a: a positive rotation moves
the points above the axis by -height x theta. The coupling is one way, as in the paper's
Fig. 3.47 (alpha_g an input): the PS's reaction on the extension is not modelled.

The parameters are ``ps.table_rotation_*`` of `config/testbed.yaml` (`ds_sim.amd_ps.PSParams`);
``table_rotation_frequency`` 0, the default, is no rotation: a_g = a_t, alpha_g = 0.
"""
import control
import numpy as np

__all__ = ['table_rotation', 'TableRotation']


def table_rotation(ps):
    """The block as a continuous `control.StateSpace`: input ``table_accel`` (a_t [m/s^2]),
    outputs ``a_g`` [m/s^2] and ``alpha_g`` [rad/s^2], states theta and theta'. Both outputs
    have a direct feedthrough (alpha_g -> a_t / r at high frequency)."""
    w = 2.0 * np.pi * ps.table_rotation_frequency
    r, H = ps.table_percussion_height, ps.table_extension_height
    A = np.array([[0.0, 1.0], [-w ** 2, -2.0 * ps.table_rotation_damping * w]])
    B = np.array([[0.0], [1.0 / r]])
    alpha = np.concatenate([A[1], B[1]])              # theta'' from [theta, theta', a_t]
    CD = np.vstack([np.array([0.0, 0.0, 1.0]) - H * alpha, alpha])
    return control.ss(A, B, CD[:, :2], CD[:, 2:], inputs=['table_accel'],
                      outputs=['a_g', 'alpha_g'], states=['theta_g', 'theta_g_dot'],
                      name='table_rotation')


class TableRotation:
    """`table_rotation` sampled at `fs` [Hz] with a_t held over each sample (exact ZOH, as the
    plant holds its inputs). `reset(a_t(0)) -> a_g(0)`; `step(a_t(k), a_t(k+1)) -> (a_g(k),
    alpha_g(k), a_g(k+1))`: the base inputs the plant holds over sample k and the PS-base
    acceleration of the next frame."""

    def __init__(self, ps, fs):
        disc = control.c2d(table_rotation(ps), 1.0 / fs, 'zoh')
        self.Ad, self.Bd = np.asarray(disc.A), np.asarray(disc.B)[:, 0]
        self.C, self.D = np.asarray(disc.C), np.asarray(disc.D)[:, 0]
        self.x = np.zeros(2)

    def reset(self, table_accel=0.0):
        self.x = np.zeros(2)
        return float(self.D[0] * table_accel)

    def step(self, table_accel, next_table_accel):
        a_g, alpha_g = self.C @ self.x + self.D * table_accel
        self.x = self.Ad @ self.x + self.Bd * table_accel
        return a_g, alpha_g, float(self.C[0] @ self.x + self.D[0] * next_table_accel)
