"""The simulated testbed: what plant_sim runs, as a block.

Four configurations (parameter ``plant``):

- ``amd_on_table``: the AMD alone on the shake table (section 4.4); w = table acceleration.
- ``amd_ps``: the AMD on the elastomeric-bearing PS on the shake table (section 4.5).
- ``amd_ps_locked``: the same with the proof mass locked (section 3.3.3.1); the valve command
  is received but moves nothing.
- ``laminar_box``: the AMD on the pile cap of the laminar box of chapter 5 (`ds_sim.laminar_box`,
  soil and piles always nonlinear, the AMD linear or nonlinear as ``fidelity``); w = cap
  acceleration. Its frame adds the cap, the pile head and the soil channels named by depth.

the first three ``linear`` (exact ZOH of eq. 3.10/3.16 with the servovalve) or ``nonlinear``
(eq. 3.4-3.6 with friction, valve saturation and end stops, `ds_sim.amd_nonlinear`). The block
measures the sensor frame of Table 3.2 and section 3.3.1.2, with optional per-channel Gaussian
noise (RMS, in the channel's SI unit) and quantisation (step, same unit).

Frame k holds the outputs at t_k, the table acceleration a_g(k), and the valve command applied
over the last sample (the one computed for frame k-1). ``load_cell`` is the force through the
load cells at the piston rod's ends: A_p dP less the friction inside the actuator
(``amd.seal_friction``, the part of ``amd.friction_force`` between the piston and the load
cells, section 3.5.1 and Fig. 3.33; nonlinear plant only). With the default 0 it is A_p dP
exactly, and the rest of the friction (rails, swivels) acts between the load cells and the
proof mass.

Amplitude-dependent bearings (``ps.bearing_reference_displacement`` > 0, `ds_sim.amd_ps`)
need the nonlinear ``amd_ps`` plant, which integrates them.

The rotating table extension (``ps.table_rotation_frequency`` > 0, `ds_sim.table`; off by
default) needs a linear plant on the PS (``amd_ps`` or ``amd_ps_locked``): the table
acceleration the block is given is then the platform's, a_t; the PS is driven by a_g and
alpha_g at its base, and the frame's ``table_accel`` is a_g there (the paper's accelerometer at
the base of the PS, Fig. 3.46d).
"""
import numpy as np

from .amd import amd_open_loop
from .amd_nonlinear import AMDNonlinear, Mechanics
from .amd_ps import amd_ps_locked, amd_ps_open_loop, bearing_springs, ps_matrices
from .blocks import LinearPlant
from .channels import PLANT_CHANNELS
from .laminar_box import LaminarBox, channel_names
from .params import ParameterError, check_nonnegative
from .table import TableRotation

__all__ = ['TestbedPlant', 'plant_channels']

def plant_channels(plant, soil=None):
    """The sensor-frame channel names of `plant`; the laminar box's soil channels are named by
    depth from its SoilParams `soil`."""
    if plant not in PLANT_CHANNELS:
        raise ParameterError('plant', plant, f'one of {sorted(PLANT_CHANNELS)}')
    if plant == 'laminar_box':
        return PLANT_CHANNELS[plant] + tuple(channel_names(soil))
    return PLANT_CHANNELS[plant]


def _ps_mechanics(amd, ps):
    """Eq. 3.15a as `Mechanics`: q = (x, x_ps, theta, z), actuator on x, a_g on x_ps."""
    springs = bearing_springs(ps)
    M, C, K = ps_matrices(ps, amd.proof_mass, ps.proof_mass_inertia,
                          horizontal_stiffness=springs is None)
    h = ps.proof_mass_height
    e1, e2 = np.eye(4)[0], np.eye(4)[1]
    return Mechanics(M=M, C=C, K=K, b=e1, g=-M @ e2, e_stroke=0,
                     accel_row=[1.0, 1.0, -h, 0.0], accel_w=1.0, output_names=('ps_accel',),
                     output_matrix=np.concatenate([np.zeros(8), e2]).reshape(1, -1),
                     output_w=[1.0], coordinate_names=('x', 'x_ps', 'theta', 'z'),
                     hysteretic=springs)


class TestbedPlant:
    """plant_sim's block. ``reset(table_accel) -> frame``, ``step(valve_command, table_accel,
    next_table_accel) -> frame`` of the next sample; `channels` names the frame entries.

    Parameters
    ----------
    plant : {'amd_on_table', 'amd_ps', 'amd_ps_locked', 'laminar_box'}
    fidelity : {'linear', 'nonlinear'}
    amd : AMDParams
    ps : PSParams
    fs : float
    servovalve : bool
        Linear plant with (eq. 3.14) or without (eq. 3.13) the servovalve.
    substeps : int
        RK4 sub-steps per sample of the nonlinear plant.
    noise, quantisation : dict, optional
        Channel name -> RMS / step, SI units.
    seed : int
        Noise generator seed (the same seed gives the same noise).
    soil, pile : SoilParams, PileParams
        The laminar box (plant ``laminar_box`` only; `substeps` are then its sub-steps).
    """

    def __init__(self, plant, fidelity, amd, ps, fs, servovalve=True, substeps=8, noise=None,
                 quantisation=None, seed=0, soil=None, pile=None):
        self.channels = plant_channels(plant, soil)
        if fidelity not in ('linear', 'nonlinear'):
            raise ParameterError('fidelity', fidelity, "'linear' or 'nonlinear'")
        self.plant, self.fidelity, self.fs = plant, fidelity, fs
        self.model = self._model(plant, fidelity, amd, ps, fs, servovalve, substeps, soil, pile)
        self._table = TableRotation(ps, fs) if ps is not None and ps.table_rotates else None
        self.piston_area = amd.piston_area
        self._seal = amd.seal_friction > 0.0         # the load cell is not A_p dP
        self._noise = self._per_channel('noise', noise)
        self._quant = self._per_channel('quantisation', quantisation)
        self._seed = seed
        names = list(self.model.output_names)
        extra = {'table_accel': len(names), 'valve_command': len(names) + 1,
                 'load_cell': len(names) + 2}
        self._index = np.array([extra[c] if c in extra else names.index(c)
                                for c in self.channels])
        self._force = names.index('force') if 'force' in names else None
        self._ext = np.zeros(len(names) + 3)
        self._has_noise = bool(self._noise.any())
        self._qmask = self._quant > 0
        self._has_quant = bool(self._qmask.any())
        self._n_inputs = len(self.model.input_names)
        if isinstance(self.model, LinearPlant):
            # the whole frame in one product: frame = C_frame [x; a_g; u_v]
            n = self.model.Ad.shape[0]
            rows = np.vstack([self.model.C, np.zeros((3, n))])
            if self._force is not None:
                rows[len(names) + 2] = -self.model.C[self._force]
            ext = np.zeros((len(names) + 3, 2))
            ext[len(names), 0] = ext[len(names) + 1, 1] = 1.0
            self._frame_matrix = np.hstack([rows, ext])[self._index]
            self._z = np.zeros(n + 2)
        else:
            self._frame_matrix = None
        self.reset()

    @staticmethod
    def _model(plant, fidelity, amd, ps, fs, servovalve, substeps, soil, pile):
        if amd.seal_friction > 0.0 and (fidelity != 'nonlinear' or plant == 'laminar_box'):
            raise ParameterError('amd.seal_friction', amd.seal_friction,
                                 "0 unless plant is 'amd_on_table' or 'amd_ps' with fidelity "
                                 "'nonlinear' (the plant with friction)")
        if ps is not None and ps.hysteretic_bearings and plant in ('amd_ps', 'amd_ps_locked') \
                and (fidelity != 'nonlinear' or plant == 'amd_ps_locked'):
            raise ParameterError('ps.bearing_reference_displacement',
                                 ps.bearing_reference_displacement,
                                 "0 (linear bearings) unless plant is 'amd_ps' with fidelity "
                                 "'nonlinear', which integrates the hysteretic bearings")
        if ps is not None and ps.table_rotates and (
                plant not in ('amd_ps', 'amd_ps_locked') or fidelity != 'linear'):
            raise ParameterError('ps.table_rotation_frequency', ps.table_rotation_frequency,
                                 "0 (no table rotation) unless plant is 'amd_ps' or "
                                 "'amd_ps_locked' with fidelity 'linear', which take alpha_g")
        if plant == 'laminar_box':
            return LaminarBox(soil, pile, amd, fs, substeps, amd_fidelity=fidelity,
                              servovalve=servovalve)
        if plant == 'amd_ps_locked':
            return LinearPlant(amd_ps_locked(ps, amd), fs)
        if fidelity == 'linear':
            sys = amd_open_loop(amd, servovalve) if plant == 'amd_on_table' else \
                amd_ps_open_loop(amd, ps, servovalve)
            return LinearPlant(sys, fs)
        mech = None if plant == 'amd_on_table' else _ps_mechanics(amd, ps)
        return AMDNonlinear(amd, fs, substeps, mechanics=mech)

    def _per_channel(self, label, mapping):
        mapping = dict(mapping or {})
        out = np.zeros(len(self.channels))
        for name, value in mapping.items():
            if name not in self.channels:
                raise ParameterError(f'{label}.{name}', value,
                                     f'a channel of plant {self.plant!r}: {list(self.channels)}')
            out[self.channels.index(name)] = check_nonnegative(f'{label}.{name}', value)
        return out

    def _measured(self, frame):
        if self._has_noise:
            frame += self._noise * self._rng.standard_normal(len(frame))
        if self._has_quant:
            q = self._qmask
            frame[q] = np.round(frame[q] / self._quant[q]) * self._quant[q]
        return frame

    def _frame(self, y, table_accel, valve_command):
        ext = self._ext
        n = len(y)
        ext[:n] = y
        ext[n] = table_accel
        ext[n + 1] = valve_command
        ext[n + 2] = 0.0 if self._force is None else -y[self._force]
        if self._seal:
            ext[n + 2] -= self.model.seal_friction()
        return self._measured(ext[self._index])

    def reset(self, table_accel=0.0):
        self._rng = np.random.default_rng(self._seed)
        y = self.model.reset()
        if self._table is not None:
            table_accel = self._table.reset(table_accel)
        return self._frame(y, table_accel, 0.0)

    def step(self, valve_command, table_accel, next_table_accel):
        alpha_g = 0.0                                    # no table rotation
        if self._table is not None:     # a_t -> a_g, alpha_g at the PS base (ds_sim.table)
            table_accel, alpha_g, next_table_accel = self._table.step(table_accel,
                                                                      next_table_accel)
        if self.plant == 'amd_ps_locked':
            u = (table_accel, alpha_g)
        elif self._n_inputs == 3:
            u = (valve_command, table_accel, alpha_g)
        else:
            u = (valve_command, table_accel)
        if self._frame_matrix is None:
            return self._frame(self.model.step(u), next_table_accel, valve_command)
        z = self._z
        n = len(z) - 2
        z[:n] = self.model.advance(u)
        z[n] = next_table_accel
        z[n + 1] = valve_command
        return self._measured(self._frame_matrix @ z)
