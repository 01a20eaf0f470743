"""Virtual subsystems (VS): the superstructures the AMD imitates (dissertation section 4.2.1).

A VS is a shear building on the base: M chi'' + C chi' + K chi = -M 1 w, chi relative to the
base, w the base acceleration. Its output is the force it transmits to the base, positive along
+x (the force of the first-storey spring and damper, plus any damper from the base to a higher
mass, as c_3 in eq. 4.7). For one DOF, eq. 4.3-4.5:

    H_Fw^VS(s) = -(c s + k) / (s^2 + 2 zeta omega s + omega^2)
"""
import math

import control
import numpy as np

from ds_sim.params import ParameterError, check_nonnegative, check_positive

__all__ = ['VirtualSubsystem', 'vs_from_config']


class VirtualSubsystem:
    """A linear VS given by mass, damping and stiffness matrices and a base-force output row.

    Parameters
    ----------
    M, C, K : array_like, (n, n)
        Mass [kg], damping [N s/m] and stiffness [N/m] matrices in coordinates relative to the
        base. M symmetric positive definite, C and K symmetric positive semidefinite.
    force_row : array_like, (2n,), optional
        Row mapping the state (chi, chi') to the force on the base. Default: the sum of all
        spring and damper forces on the masses, ``1' K chi + 1' C chi'``, which by Newton's
        law equals ``-sum m_i (chi_i'' + w)``; for eq. 4.6 it is eq. 4.7,
        ``k_1 chi_1 + c_1 chi_1' + c_3 chi_2'``.
    name : str
        Shown in reports.

    The constructors `one_dof`, `from_mck`, `two_dof`, `two_dof_realistic`,
    `two_dof_exaggerated` and `shear_building` cover the systems of the paper.
    """

    def __init__(self, M, C, K, force_row=None, name='VS'):
        M, C, K = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (M, C, K))
        n = M.shape[0]
        for label, mat in (('M', M), ('C', C), ('K', K)):
            if mat.shape != (n, n):
                raise ParameterError(label, mat.shape, f'a {n}x{n} matrix like M')
            if not np.all(np.isfinite(mat)):
                raise ParameterError(label, mat.tolist(), 'finite values')
            if not np.allclose(mat, mat.T, rtol=1e-12, atol=0.0):
                raise ParameterError(label, mat.tolist(), 'a symmetric matrix')
        if np.any(np.diag(M) <= 0) or np.min(np.linalg.eigvalsh(M)) <= 0:
            raise ParameterError('M', M.tolist(), 'positive definite (all masses > 0)')
        if np.any(np.diag(K) <= 0):
            raise ParameterError('K', K.tolist(), 'every storey stiffness > 0')
        for label, mat in (('C', C), ('K', K)):
            if np.min(np.linalg.eigvalsh(mat)) < -1e-9 * max(1.0, np.max(np.abs(mat))):
                raise ParameterError(label, mat.tolist(), 'positive semidefinite')
        self.M, self.C, self.K, self.name = M, C, K, name
        if force_row is None:
            force_row = np.concatenate([K.sum(axis=0), C.sum(axis=0)])
        self.force_row = np.asarray(force_row, dtype=float)
        poles = np.linalg.eigvals(self.A)
        if np.max(poles.real) >= 0.0:
            raise ParameterError(name, poles.tolist(),
                                 'a stable VS (all poles in the open left half plane)')

    # -- constructors ------------------------------------------------------------------------
    @classmethod
    def from_mck(cls, m, c, k, name=None):
        """One-DOF VS from mass [kg], damping [N s/m], stiffness [N/m] (eq. 4.3)."""
        m, k = check_positive('m', m), check_positive('k', k)
        c = check_nonnegative('c', c)
        return cls([[m]], [[c]], [[k]], name=name or f'1-DOF VS m={m:.4g} kg k={k:.4g} N/m')

    @classmethod
    def one_dof(cls, f_hz, zeta, mass):
        """One-DOF VS from natural frequency [Hz], damping ratio and mass [kg] (eq. 4.26)."""
        f_hz, mass = check_positive('f_hz', f_hz), check_positive('mass', mass)
        zeta = check_nonnegative('zeta', zeta)
        w = 2 * math.pi * f_hz
        return cls.from_mck(mass, 2 * zeta * w * mass, w ** 2 * mass,
                            name=f'1-DOF VS {f_hz:g} Hz, zeta {zeta:g}, m {mass:.6g} kg')

    @classmethod
    def two_dof(cls, m1, m2, k1, k2, c1, c2, c3=0.0, name=None):
        """Two-DOF VS of eq. 4.6-4.7 (c_3 is a damper from the base to the top mass)."""
        m1, m2 = check_positive('m1', m1), check_positive('m2', m2)
        k1, k2 = check_positive('k1', k1), check_positive('k2', k2)
        c1, c2, c3 = (check_nonnegative(n, v) for n, v in (('c1', c1), ('c2', c2), ('c3', c3)))
        M = np.diag([m1, m2])
        C = np.array([[c1 + c2, -c2], [-c2, c2 + c3]])
        K = np.array([[k1 + k2, -k2], [-k2, k2]])
        return cls(M, C, K, name=name or '2-DOF VS')

    @classmethod
    def two_dof_realistic(cls, f_hz, zeta, total_mass):
        """Two identical stacked one-DOF systems of frequency f and damping zeta (4.4.2.1)."""
        f_hz, total_mass = check_positive('f_hz', f_hz), check_positive('total_mass', total_mass)
        zeta = check_nonnegative('zeta', zeta)
        m, w = total_mass / 2, 2 * math.pi * f_hz
        k, c = w ** 2 * m, 2 * zeta * w * m
        return cls.two_dof(m, m, k, k, c, c, 0.0,
                           name=f'2-DOF realistic VS {f_hz:g} Hz, zeta {zeta:g}')

    @classmethod
    def two_dof_exaggerated(cls, f_hz, zeta, total_mass):
        """Stacked two-DOF system exaggerating the second mode (section 4.4.2.2)."""
        f_hz, total_mass = check_positive('f_hz', f_hz), check_positive('total_mass', total_mass)
        zeta = check_nonnegative('zeta', zeta)
        m, w = total_mass / 2, 2 * math.pi * f_hz
        k2 = w ** 2 * m
        c = 2 * zeta * w * m
        return cls.two_dof(m, m, 4 * k2, k2, c, 0.0, c,
                           name=f'2-DOF exaggerated VS {f_hz:g} Hz, zeta {zeta:g}')

    @classmethod
    def shear_building(cls, M, C, K, name='n-DOF shear building'):
        """General n-DOF VS from M, C, K relative to the base (base force as in the class)."""
        return cls(M, C, K, name=name)

    # -- models ------------------------------------------------------------------------------
    @property
    def dof(self):
        return self.M.shape[0]

    @property
    def A(self):
        n = self.dof
        Minv = np.linalg.inv(self.M)
        return np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ self.K, -Minv @ self.C]])

    @property
    def E(self):
        n = self.dof
        return np.concatenate([np.zeros(n), -np.ones(n)]).reshape(-1, 1)

    def natural_frequencies(self):
        """Undamped natural frequencies [Hz], ascending."""
        lam = np.linalg.eigvals(np.linalg.solve(self.M, self.K))
        return np.sort(np.sqrt(lam.real)) / (2 * math.pi)

    def ss(self):
        """State-space model (eq. 4.4, 4.8): input ``w`` [m/s^2], output ``force`` [N]."""
        n = self.dof
        states = [f'chi{i + 1}' for i in range(n)] + [f'chi{i + 1}_dot' for i in range(n)]
        return control.ss(self.A, self.E, self.force_row.reshape(1, -1), [[0.0]],
                          inputs=['w'], outputs=['force'], states=states, name='vs')

    def H_Fw(self):
        """Base acceleration -> base force transfer function (eq. 4.5), `control.TransferFunction`.

        Built from poles, invariant zeros and the first non-zero Markov parameter, so it carries
        no spurious leading coefficients.
        """
        from .design import ss_to_tf
        return ss_to_tf(self.ss())

    def __repr__(self):
        return f'<VirtualSubsystem {self.name}, f = {np.round(self.natural_frequencies(), 3)} Hz>'

    def describe(self):
        """Plain dict for configs and reports."""
        return {'name': self.name, 'M': self.M.tolist(), 'C': self.C.tolist(),
                'K': self.K.tolist(), 'force_row': self.force_row.tolist(),
                'natural_frequencies_hz': self.natural_frequencies().tolist()}


_VS_TYPES = {
    'one_dof': ('f_hz', 'zeta', 'mass'),
    'mck': ('m', 'c', 'k'),
    'two_dof': ('m1', 'm2', 'k1', 'k2', 'c1', 'c2', 'c3'),
    'two_dof_realistic': ('f_hz', 'zeta', 'total_mass'),
    'two_dof_exaggerated': ('f_hz', 'zeta', 'total_mass'),
    'shear_building': ('M', 'C', 'K'),
}


def _square(name, value):
    """A matrix given nested, or flat row-major (ROS parameters have no 2-D arrays)."""
    a = np.asarray(value, dtype=float)
    if a.ndim == 1:
        n = int(round(math.sqrt(a.size)))
        if n * n != a.size:
            raise ParameterError(f'vs.{name}', list(value),
                                 'an n x n matrix, nested or flat row-major (n^2 values)')
        a = a.reshape(n, n)
    return a


def vs_from_config(mapping, proof_mass):
    """A `VirtualSubsystem` from a plain mapping, as in a scenario file.

    ``{'type': 'one_dof', 'f_hz': 5.0, 'zeta': 0.05}``; for ``shear_building`` the matrices
    ``M``, ``C``, ``K`` nested or flat row-major; mass-like keys (``mass``,
    ``total_mass``) default to the AMD proof mass `proof_mass` [kg], as in the paper, where the
    VS weight is carried physically by the proof mass (section 4.2.4).
    """
    mapping = dict(mapping)
    kind = mapping.pop('type', 'one_dof')
    if kind not in _VS_TYPES:
        raise ParameterError('vs.type', kind, f'one of {sorted(_VS_TYPES)}')
    keys = _VS_TYPES[kind]
    unknown = sorted(set(mapping) - set(keys))
    if unknown:
        raise ParameterError(f'vs.{unknown[0]}', mapping[unknown[0]],
                             f'a key of a {kind!r} VS: {list(keys)}')
    for key in ('mass', 'total_mass'):
        if key in keys:
            mapping.setdefault(key, proof_mass)
    if kind == 'two_dof':
        mapping.setdefault('c3', 0.0)
    missing = [k for k in keys if k not in mapping]
    if missing:
        raise ParameterError(f'vs.{missing[0]}', None, f'a value (required for a {kind!r} VS)')
    if kind == 'shear_building':
        mapping = {k: _square(k, mapping[k]) for k in keys}
    build = {'one_dof': VirtualSubsystem.one_dof, 'mck': VirtualSubsystem.from_mck,
             'two_dof': VirtualSubsystem.two_dof,
             'two_dof_realistic': VirtualSubsystem.two_dof_realistic,
             'two_dof_exaggerated': VirtualSubsystem.two_dof_exaggerated,
             'shear_building': VirtualSubsystem.shear_building}[kind]
    return build(**{k: mapping[k] for k in keys})
