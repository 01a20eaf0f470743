"""The laminar box of chapter 5: soil column, pile group, pile cap and the AMD on the cap.

The physical subsystem of the SFSI tests (section 5.2): 15.5 ft of saturated sand in the
laminar box (`ds_sim.soil.SoilColumn`), six 10.5-ft schedule-80 steel pipes of 1 in nominal
diameter driven 10 ft into it, steel plates on their heads carrying the AMD. Every
displacement is lateral and relative to the box base, whose acceleration a_g drives the model.

Pile group (a documented reduced model):

- the six piles deflect together under the rigid cap, as one Euler-Bernoulli beam of the
  group's bending stiffness n E I and mass, fixed against rotation at the cap (the plates
  are welded to the heads); the beam's nodes are the cap (at the stick-up above the surface)
  and points along the embedded length every `element_length`; the rotations are condensed
  out (static condensation: the pile's rotary inertia is neglected), so each node has one
  lateral degree of freedom;
- each embedded node is tied to the soil by a p-y spring of its tributary length, the API
  RP 2A sand curve p = A p_u tanh(k z y / (A p_u)) (Reese, Cox and Koop 1974), with
  p_u = min((C1 z + C2 D) gamma' z, C3 D gamma' z) and C1, C2, C3 from the friction angle;
  y is the pile's displacement minus the soil's at the node's depth (interpolated between
  the layer centres), so the soil's motion loads the pile (kinematic interaction) and the
  cap's inertia loads the soil (inertial interaction); Masing unloading and reloading as the
  soil springs; both k and p_u scale with the local effective stress, (1 - r_u), and a group
  p-multiplier; with `gap_drag` C_d < 1, the share 1 - C_d of the spring is the soil in
  front of and behind the pile, each side a Masing spring that pushes but cannot pull: the
  soil that yields stays where the pile pushed it (the branch's zero of force), leaving a
  gap the pile crosses against the drag, the share C_d, a Masing spring of the whole curve
  scaled (Boulanger et al. 1999's gap and drag, in the API curve's shape); a dashpot in
  parallel stands for the radiation damping, the frequency-independent
  c = 2 D rho (V_s + V_La) per unit length, V_La = 3.4 V_s / (pi (1 - nu)) Lysmer's analogue
  velocity (Gazetas and Dobry 1984), V_s from the soil's G_max there;
- the AMD (`ds_sim.amd.amd_open_loop`, or `AMDNonlinear` with friction, valve saturation and
  end stops) sits on the cap: its base acceleration is the cap's absolute acceleration and the
  cap carries the reaction of everything that accelerates the proof mass, -M_t a_proof.

Integration: one explicit central-difference (velocity Verlet) step of the soil, pile and cap
per sub-step, `substeps` per sample, checked against every mode (`ds_sim.soil.check_substeps`);
the AMD advances one sub-step with the cap acceleration of the previous sub-step, and its
force is held over the sub-step (a staggered coupling, one sub-step of lag). The sub-steps run
in the compiled kernels of `ds_sim.kernels`, the linear AMD's state-space step with them; the
nonlinear AMD (its own compiled RK4) is stepped between them.
"""
import dataclasses
import math

import numpy as np

from .amd import amd_open_loop
from .amd_nonlinear import AMDNonlinear
from .blocks import LinearPlant
from .params import ParameterError, TestbedSection, check_positive, check_range
from .soil import (G, MasingSprings, SoilColumn, check_substeps, elastic_forces, kernel_actuator,
                   kernel_piles, profile, verlet_substeps)

__all__ = ['PileParams', 'LaminarBox', 'api_sand_coefficients', 'channel_names']


@dataclasses.dataclass(frozen=True)
class PileParams(TestbedSection):
    """Pile group, cap and p-y springs of the laminar box, SI. Geometry from section 5.2 (ASME
    B36.10 for the 1-in schedule-80 pipe); the cap mass and the sand's p-y properties are not in
    the dissertation and are assumptions to be replaced by a lab's own: phi' = 32 deg and
    k = 11 MN/m^3 are between Reese, Cox and Koop's (1974) submerged loose (5.4 MN/m^3) and
    medium (16.3 MN/m^3) sand, matching the D_r of about 50 % of `SoilParams`."""

    section = 'pile'

    count: float = 6.0                        # piles in the group [-]
    length: float = 3.2004                    # pile length [m]: 10.5 ft
    embedment: float = 3.048                  # embedded length [m]: 10 ft
    outer_diameter: float = 0.033401          # D [m]: 1.315 in (1 in nominal)
    wall_thickness: float = 0.0045466         # [m]: 0.179 in (schedule 80)
    youngs_modulus: float = 2.0e11            # E [Pa]: steel
    steel_density: float = 7850.0             # [kg/m^3]
    element_length: float = 0.1524            # beam element along the embedment [m]: 6 in
    cap_mass: float = 400.0                   # plates and the AMD's fixed parts [kg] (assumed)
    friction_angle: float = 32.0              # phi' of the sand [deg]
    subgrade_modulus: float = 1.1e7           # k of the p-y curve, E_py = k z [N/m^3]
    cyclic_factor: float = 0.9                # A of the p-y curve (0.9: cyclic loading) [-]
    group_factor: float = 1.0                 # p-multiplier for the group [-]
    poisson_ratio: float = 0.3                # nu of the sand, for the radiation dashpots [-]
    radiation_damping: float = 1.0            # factor on the radiation dashpots (0: none) [-]
    gap_drag: float = 1.0                     # share of the p-y resistance left in a gap (1: no
                                              # gap; Boulanger et al.'s (1999) C_d) [-]

    def __post_init__(self):
        for name in ('length', 'embedment', 'outer_diameter', 'wall_thickness',
                     'youngs_modulus', 'steel_density', 'element_length', 'subgrade_modulus'):
            check_positive(name, getattr(self, name))
        check_range('cap_mass', self.cap_mass, 0.0, 1e6)
        check_range('friction_angle', self.friction_angle, 20.0, 45.0)
        check_range('cyclic_factor', self.cyclic_factor, 0.1, 3.0)
        check_range('group_factor', self.group_factor, 0.05, 1.0)
        check_range('poisson_ratio', self.poisson_ratio, 0.0, 0.49)
        check_range('radiation_damping', self.radiation_damping, 0.0, 10.0)
        check_range('gap_drag', self.gap_drag, 0.01, 1.0)       # the drag: a spring, k > 0
        if self.count != int(self.count) or self.count < 1:
            raise ParameterError('count', self.count, 'a whole number of piles >= 1')
        if self.embedment > self.length:
            raise ParameterError('embedment', self.embedment, f'<= length = {self.length} m')
        if 2.0 * self.wall_thickness >= self.outer_diameter:
            raise ParameterError('wall_thickness', self.wall_thickness,
                                 f'< outer_diameter / 2 = {self.outer_diameter / 2:.6g} m')

    @property
    def second_moment(self):
        """I of one pipe [m^4]."""
        d_in = self.outer_diameter - 2.0 * self.wall_thickness
        return math.pi / 64.0 * (self.outer_diameter ** 4 - d_in ** 4)

    @property
    def mass_per_length(self):
        """Steel mass of one pipe per metre [kg/m]."""
        d_in = self.outer_diameter - 2.0 * self.wall_thickness
        return self.steel_density * math.pi / 4.0 * (self.outer_diameter ** 2 - d_in ** 2)


def api_sand_coefficients(friction_angle_deg):
    """C1, C2, C3 of the API RP 2A sand p-y curve for a friction angle phi' [deg]
    (Reese, Cox and Koop 1974; alpha = phi'/2, beta = 45 + phi'/2, K0 = 0.4, Ka the active
    Rankine coefficient)."""
    phi = math.radians(friction_angle_deg)
    alpha, beta = phi / 2.0, math.pi / 4.0 + phi / 2.0
    k0, ka = 0.4, math.tan(math.pi / 4.0 - phi / 2.0) ** 2
    tb, tbp = math.tan(beta), math.tan(beta - phi)
    c1 = (k0 * math.tan(phi) * math.sin(beta) / (tbp * math.cos(alpha))
          + tb ** 2 * math.tan(alpha) / tbp
          + k0 * tb * (math.tan(phi) * math.sin(beta) - math.tan(alpha)))
    c2 = tb / tbp - ka
    c3 = ka * (tb ** 8 - 1.0) + k0 * math.tan(phi) * tb ** 4
    return c1, c2, c3


def _beam_stiffness(z, ei):
    """Lateral stiffness [N/m] of a beam through nodes at depths z (the first, the cap, fixed
    against rotation), the rotations condensed out; and the row giving the moment at the
    cap [N m] from the lateral displacements."""
    n = len(z)
    K = np.zeros((2 * n, 2 * n))                # DOFs (w_0, theta_0, w_1, theta_1, ...)
    for i in range(n - 1):
        L = z[i + 1] - z[i]
        k = ei / L ** 3 * np.array([[12.0, 6 * L, -12.0, 6 * L],
                                    [6 * L, 4 * L * L, -6 * L, 2 * L * L],
                                    [-12.0, -6 * L, 12.0, -6 * L],
                                    [6 * L, 2 * L * L, -6 * L, 4 * L * L]])
        K[2 * i:2 * i + 4, 2 * i:2 * i + 4] += k
    w, theta = np.arange(0, 2 * n, 2), np.arange(3, 2 * n, 2)      # theta_0 = 0: fixed head
    k_tt_inv_k_tw = np.linalg.solve(K[np.ix_(theta, theta)], K[np.ix_(theta, w)])
    condensed = K[np.ix_(w, w)] - K[np.ix_(w, theta)] @ k_tt_inv_k_tw
    head_moment = K[1, w] - K[1, theta] @ k_tt_inv_k_tw
    return condensed, head_moment


def _interpolation(z, points):
    """Matrix T with T @ values = the values at `points` (depths) interpolated linearly at
    depths z, held at the end values beyond them."""
    eye = np.eye(len(points))
    return np.column_stack([np.interp(z, points, eye[j]) for j in range(len(points))])


def channel_names(soil):
    """The sensor-frame names of the soil's channels (SoilParams `soil`), by depth in mm: per
    layer centre ``soil_accel_<d>mm`` and ``soil_disp_<d>mm``, per spring midpoint
    ``soil_tau_<d>mm`` and ``soil_ru_<d>mm``."""
    layer_depth, spring_depth = profile(soil)[:2]
    layers = [f'{round(1000 * z)}mm' for z in layer_depth]
    springs = [f'{round(1000 * z)}mm' for z in spring_depth]
    return ([f'soil_accel_{d}' for d in layers] + [f'soil_disp_{d}' for d in layers] +
            [f'soil_tau_{d}' for d in springs] + [f'soil_ru_{d}' for d in springs])


class LaminarBox:
    """Soil, pile group, cap and AMD, sample by sample: ``step((valve_command, a_g)) ->
    outputs`` (named by `output_names`), the inputs held over the sample.

    Parameters
    ----------
    soil : SoilParams
    pile : PileParams
    amd : AMDParams
    fs : float
        Sample rate [Hz].
    substeps : int
        Integration sub-steps per sample.
    nonlinear : bool
        False: linear soil and p-y springs of their small-strain stiffness, no pore pressure.
    amd_fidelity : {'linear', 'nonlinear'}
    servovalve : bool
        The linear AMD with (eq. 3.14) or without (eq. 3.13) the servovalve.
    """

    input_names = ('valve_command', 'w')

    def __init__(self, soil, pile, amd, fs=1024.0, substeps=8, nonlinear=True,
                 amd_fidelity='linear', servovalve=True):
        if pile.embedment >= soil.depth:
            raise ParameterError('pile.embedment', pile.embedment,
                                 f'< soil.depth = {soil.depth} m')
        self.soil_params, self.pile, self.amd_params = soil, pile, amd
        self.nonlinear = nonlinear
        self.column = SoilColumn(soil, fs, substeps, nonlinear)      # checks fs and substeps
        self.fs, self.substeps, self.dt = self.column.fs, self.column.substeps, self.column.dt
        n_el = max(1, round(pile.embedment / pile.element_length))
        embedded = np.linspace(0.0, pile.embedment, n_el + 1)
        stick_up = pile.length - pile.embedment
        self.pile_depth = embedded if stick_up == 0.0 else np.append(-stick_up, embedded)
        n_p, n_s = len(self.pile_depth), len(self.column.mass)
        self._pile_k, self._moment_row = _beam_stiffness(
            self.pile_depth, pile.count * pile.youngs_modulus * pile.second_moment)
        self._moment_row = self._moment_row / pile.count                   # per pile
        tributary = 0.5 * (np.diff(self.pile_depth, prepend=self.pile_depth[0]) +
                           np.diff(self.pile_depth, append=self.pile_depth[-1]))
        pile_mass = pile.count * pile.mass_per_length * tributary
        pile_mass[0] += pile.cap_mass
        self.mass = np.concatenate([self.column.mass, pile_mass])
        self._soil = slice(0, n_s)
        self._piles = slice(n_s, n_s + n_p)
        self.cap = n_s
        # p-y springs at the embedded nodes below the surface (zero strength at z = 0)
        py = self.pile_depth > 0.0
        self._py_nodes = np.flatnonzero(py) + n_s
        z, trib = self.pile_depth[py], tributary[py]
        gamma_eff = (soil.saturated_density - soil.water_density) * G
        c1, c2, c3 = api_sand_coefficients(pile.friction_angle)
        d = pile.outer_diameter
        p_u = np.minimum((c1 * z + c2 * d) * gamma_eff * z, c3 * d * gamma_eff * z)
        scale = pile.count * pile.group_factor * trib
        self._py_k = scale * pile.subgrade_modulus * z                     # [N/m]
        self._py_ref = pile.cyclic_factor * p_u / (pile.subgrade_modulus * z)   # [m]
        self._soil_at_py = _interpolation(z, np.append(self.column.depth, soil.depth))[:, :-1]
        self._springs_at_py = _interpolation(z, self.column.spring_depth)
        if amd_fidelity == 'linear':
            self.amd = LinearPlant(amd_open_loop(amd, servovalve), fs * self.substeps)
        elif amd_fidelity == 'nonlinear':
            self.amd = AMDNonlinear(amd, fs * self.substeps, 1)
        else:
            raise ParameterError('amd_fidelity', amd_fidelity, "'linear' or 'nonlinear'")
        names = list(self.amd.output_names)
        self._amd_accel = names.index('amd_accel')
        self._amd_frame = [names.index(n) for n in ('lvdt', 'delta_p', 'amd_accel', 'force')]
        v_s = np.sqrt(self._springs_at_py @ self.column.g_max / soil.saturated_density)
        v_la = 3.4 * v_s / (math.pi * (1.0 - pile.poisson_ratio))
        self._py_c = pile.radiation_damping * scale * 2.0 * d * soil.saturated_density * (
            v_s + v_la)
        check_substeps(self.mass, *self.linear_matrices(), fs, self.substeps)
        self.output_names = (('lvdt', 'delta_p', 'amd_accel', 'force', 'cap_accel', 'cap_disp',
                              'pile_head_moment') + tuple(channel_names(soil)))
        self.reset()

    # ------------------------------------------------------------------ linear model
    def linear_matrices(self):
        """Small-strain stiffness K [N/m] and damping C [N s/m] of soil, piles and cap (the
        AMD is not included), DOFs: soil layers top first, then the pile nodes, cap first."""
        n = len(self.mass)
        K, C = np.zeros((n, n)), np.zeros((n, n))
        K[self._soil, self._soil] = self.column.stiffness_matrix()
        C[self._soil, self._soil] = self.column.damping_matrix()
        K[self._piles, self._piles] += self._pile_k
        coupling = np.zeros((len(self._py_nodes), n))           # y = pile - soil
        coupling[np.arange(len(self._py_nodes)), self._py_nodes] = 1.0
        coupling[:, self._soil] -= self._soil_at_py
        K += coupling.T @ (self._py_k[:, None] * coupling)
        C += coupling.T @ (self._py_c[:, None] * coupling)
        return K, C

    def natural_frequencies(self):
        """Small-strain natural frequencies [Hz] of soil, piles and cap, the AMD's proof mass
        fixed to the cap (its mass added there)."""
        m = self.mass.copy()
        m[self.cap] += self.amd_params.proof_mass
        s = 1.0 / np.sqrt(m)
        w2 = np.linalg.eigvalsh(self.linear_matrices()[0] * np.outer(s, s))
        return np.sqrt(np.maximum(w2, 0.0)) / (2.0 * math.pi)

    # ------------------------------------------------------------------ time stepping
    def reset(self):
        """At rest, no pore pressure, no history; returns the outputs at t = 0."""
        n = len(self.mass)
        self.q, self.v = np.zeros(n), np.zeros(n)     # relative to the box base [m], [m/s]
        self.column.reset()
        self.py_springs = MasingSprings(len(self._py_nodes), 'tanh')     # the drag, or all
        self.gap_faces = (MasingSprings(len(self._py_nodes), 'tanh'),    # in front, behind
                          MasingSprings(len(self._py_nodes), 'tanh'))
        # [J]: the work of -m a_g and of the AMD on the cap, the dissipation of the soil's and
        # the p-y dashpots, the work done on the soil and on the p-y springs
        self.energies = np.zeros(4)
        self._elastic = np.zeros(n)
        self._accel = np.zeros(n)                     # absolute accelerations [m/s^2]
        piles = kernel_piles(self._pile_k, self._soil_at_py, self._springs_at_py,
                             self._py_nodes, self._py_k * self.pile.gap_drag,
                             self._py_ref, self._py_c, self.py_springs,
                             self._py_k * (1.0 - self.pile.gap_drag), self.gap_faces)
        self._amd_y = self.amd.reset()
        actuator = kernel_actuator(self.cap, self.amd_params.proof_mass, self.amd if isinstance(
            self.amd, LinearPlant) else None, self._amd_accel)
        self._state = (self.q, self.v, self._elastic, self._accel, self.mass, self.dt,
                       self.column.kernel_column, piles, actuator, MasingSprings.MEMORY,
                       self.nonlinear, self.energies)
        elastic_forces(self.q, self._elastic, self.column.kernel_column, piles,
                       MasingSprings.MEMORY, self.nonlinear, self.energies)
        verlet_substeps(0, 0.0, 0.0, 0.0, *self._state)     # compiled (or cached) now
        return self._outputs()

    def step(self, u):
        """Advance one sample with the valve command [V] and the box base acceleration a_g
        [m/s^2] held; returns the outputs at the next sample."""
        valve_command, a_g = u
        a_g = float(a_g)
        if isinstance(self.amd, LinearPlant):        # stepped in the kernel, every sub-step
            verlet_substeps(self.substeps, a_g, float(valve_command), 0.0, *self._state)
            self._amd_y = self.amd.C @ self.amd.x
            return self._outputs()
        for _ in range(self.substeps):
            self._amd_y = self.amd.step((valve_command, self._accel[self.cap]))
            verlet_substeps(1, a_g, 0.0, self.amd_params.proof_mass *
                            self._amd_y[self._amd_accel], *self._state)
        return self._outputs()

    def _outputs(self):
        soil = self._soil
        cap = [self._accel[self.cap], self.q[self.cap],
               float(self._moment_row @ self.q[self._piles])]
        return np.concatenate([self._amd_y[self._amd_frame], cap, self._accel[soil], self.q[soil],
                               self.column.springs.f, self.column.ru])

    def gap_width(self):
        """The gap [m] at each p-y node (depths `pile_depth[pile_depth > 0]`): the distance
        between the soil's faces in front of and behind the pile (0 without `gap_drag` < 1)."""
        front, back = self.gap_faces
        return front.x - back.x

    def energy(self):
        """(input, kinetic, spring work, viscous) [J] since `reset`: the work of -m a_g and of
        the AMD on the cap equals the kinetic energy plus the work done on the soil springs,
        the pile and the p-y springs (stored and hysteretic) plus the viscous dissipation."""
        supplied, viscous, soil, py = map(float, self.energies)
        pile = self.q[self._piles]
        spring = soil + py + 0.5 * float(pile @ self._pile_k @ pile)
        return supplied, 0.5 * float(self.mass @ self.v ** 2), spring, viscous
