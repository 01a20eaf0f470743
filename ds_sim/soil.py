"""Laminar-box soil column: a lumped-mass shear beam with hysteretic, pore-pressure-degraded
shear springs (chapter 5's physical subsystem, issue 6; the pile group is not modelled yet).

The saturated sand of the SEESL laminar box (15.5 ft deep in 6-in laminates, inner plan
16.5 ft x 9 ft, section 5.2) is one mass per laminate layer: the layer's soil and its laminate
ring, at the layer's mid-depth. Adjacent masses are joined by a shear spring of the soil between
their centres, the bottom one to the box base, whose acceleration drives the column. Displacements
are relative to the base; the ground motion enters as the inertial load -m a_g.

Shear spring of layer interface j (area A, length h between the centres), strain
gamma = (u_above - u_below) / h, stress tau, force F = tau A:

- small-strain modulus G_max = 1000 K2max sqrt(c sigma'_m) [Pa] (Seed and Idriss 1970,
  G_max = 1000 K2max (sigma'_m)^0.5 in psf, c = 47.880 Pa/psf), sigma'_m = (1 + 2 K0)/3
  sigma'_v0, so G grows with sqrt(sigma'_v); or a uniform shear-wave velocity (`uniform_vs`);
- hyperbolic backbone tau = G gamma / (1 + |gamma| / gamma_ref) (Hardin and Drnevich 1972),
  gamma_ref = gamma_ref,1 (sigma'_m / p_a)^n growing with confinement (Darendeli 2001: for a
  clean sand, PI = 0, gamma_ref,1 = 0.0352 % at p_a = 1 atm and n = 0.3483); unloading and
  reloading by the extended Masing rules with a memory of reversals (`MasingSprings`);
- excess pore pressure by dissipated energy (Berrill and Davis 1985):
  r_u = alpha (W_d / sigma'_v0)^beta, W_d the hysteretic energy dissipated per unit volume.
  The effective stress (1 - r_u) sigma'_v0 scales G by sqrt(1 - r_u) and gamma_ref by
  (1 - r_u)^n, as their dependences on sigma'_m. r_u is held below `ru_max` so the
  column keeps a stiffness (liquefaction is r_u reaching it);
- a small viscous damping, stiffness-proportional, `viscous_damping` at the first mode, and
  the friction of the laminates' bearings, a Coulomb force `laminate_friction` at each
  interface (tanh-regularised over `friction_velocity`).

Integration: explicit central differences (velocity Verlet) at `substeps` per sample; the step
is checked against every mode at the start (`check_substeps`). The sub-steps and the Masing
rules are compiled (numba, `ds_sim.kernels`).
"""
import dataclasses
import math

import numpy as np
import scipy.optimize

from .params import ParameterError, TestbedSection, check_nonnegative, check_positive, check_range
from .units import G
from .kernels import (_DIRECTION, _DISSIPATED, _F, _K, _X, _X_REF, elastic_forces,
                      masing_advance, masing_backbone, masing_deformation, verlet_substeps,
                      viscous_forces)

__all__ = ['SoilParams', 'SoilColumn', 'profile', 'MasingSprings', 'check_substeps',
           'cyclic_stress_ratio', 'cycles_to_liquefaction', 'ru_alpha_for', 'overburden',
           'kernel_piles', 'kernel_actuator', 'elastic_forces', 'verlet_substeps', 'G']

PSF = 47.880259          # Pa per lb/ft^2
ATMOSPHERE = 101325.0    # p_a [Pa]


@dataclasses.dataclass(frozen=True)
class SoilParams(TestbedSection):
    """Soil column of the laminar box, SI. Geometry from section 5.2; the sand properties are
    typical of a loose-to-medium saturated clean sand (the dissertation gives none), to be
    replaced by a lab's own: K2max = 35 (D_r about 50 %, Seed and Idriss 1970), gamma_ref of a
    clean sand (Darendeli 2001). The energy model takes the square-root form of Berrill and
    Davis (1985), beta = 0.5, with alpha = 1.24 calibrated (`ru_alpha_for`) to what section
    5.4 says of its sand: the onset of liquefaction at CSR 0.2, here in 15 cycles of the
    element test at mid-depth; calibrate it to the lab's own sand before trusting r_u."""

    section = 'soil'

    depth: float = 4.7244                     # soil height H [m]: 15.5 ft
    layer_thickness: float = 0.1524           # laminate height h [m]: 6 in
    plan_length: float = 5.0292               # inner plan of the box [m]: 16.5 ft
    plan_width: float = 2.7432                #                            9 ft
    saturated_density: float = 1950.0         # rho_sat [kg/m^3]
    water_density: float = 1000.0             # [kg/m^3]
    k2max: float = 35.0                       # Seed-Idriss modulus coefficient [-]
    k0: float = 0.5                           # at-rest earth pressure coefficient [-]
    uniform_vs: float = 0.0                   # > 0: uniform profile of this V_s [m/s]
    reference_strain: float = 3.52e-4         # gamma_ref of the backbone at sigma'_m = 1 atm
    reference_strain_exponent: float = 0.3483  # n of gamma_ref ~ sigma'_m^n [-] (0: uniform)
    laminate_mass: float = 0.0                # ring mass per laminate [kg] (box-specific)
    laminate_friction: float = 0.0            # friction of the bearings between laminates [N]
    friction_velocity: float = 1e-3           # v_eps of its tanh regularisation [m/s]
    viscous_damping: float = 0.01             # stiffness-proportional, at the first mode [-]
    ru_alpha: float = 1.24                    # energy model r_u = alpha (W/sigma')^beta
    ru_beta: float = 0.5
    ru_max: float = 0.98                      # r_u limit (liquefied)

    def __post_init__(self):
        for name in ('depth', 'layer_thickness', 'plan_length', 'plan_width',
                     'saturated_density', 'water_density', 'k2max', 'reference_strain'):
            check_positive(name, getattr(self, name))
        check_positive('friction_velocity', self.friction_velocity)
        for name in ('uniform_vs', 'laminate_mass', 'laminate_friction', 'viscous_damping',
                     'ru_alpha'):
            check_nonnegative(name, getattr(self, name))
        check_range('k0', self.k0, 0.1, 3.0)
        check_range('reference_strain_exponent', self.reference_strain_exponent, 0.0, 1.0)
        check_range('ru_beta', self.ru_beta, 0.05, 5.0)
        check_range('ru_max', self.ru_max, 0.0, 0.999)
        if self.saturated_density <= self.water_density:
            raise ParameterError('saturated_density', self.saturated_density,
                                 f'> water_density = {self.water_density} kg/m^3')
        n = self.depth / self.layer_thickness
        if abs(n - round(n)) > 1e-6 or round(n) < 2:
            raise ParameterError('layer_thickness', self.layer_thickness,
                                 f'dividing depth = {self.depth:.6g} m into >= 2 whole layers')

    @property
    def layers(self):
        return int(round(self.depth / self.layer_thickness))

    @property
    def area(self):
        return self.plan_length * self.plan_width


def overburden(p, z):
    """Initial total and effective vertical stress [Pa] at depth z [m] (water table at the
    surface)."""
    return p.saturated_density * G * z, (p.saturated_density - p.water_density) * G * z


def profile(p):
    """Depths [m] of the layer centres (top first) and of the springs' midpoints (spring j
    joins centre j to centre j+1, the last one to the base), and the springs' small-strain
    moduli G_max [Pa] and reference strains gamma_ref [-] at their midpoints."""
    n, h = p.layers, p.layer_thickness
    z_mass = (np.arange(n) + 0.5) * h
    z_spring = np.append(z_mass[1:], p.depth)
    z_spring = 0.5 * (z_mass + z_spring)
    sigma_m = (1.0 + 2.0 * p.k0) / 3.0 * overburden(p, z_spring)[1]
    if p.uniform_vs > 0.0:
        g_max = np.full(n, p.saturated_density * p.uniform_vs ** 2)
    else:
        g_max = 1000.0 * p.k2max * np.sqrt(PSF * sigma_m)
    gamma_ref = p.reference_strain * (sigma_m / ATMOSPHERE) ** p.reference_strain_exponent
    return z_mass, z_spring, g_max, gamma_ref


def cycles_to_liquefaction(params, csr, depth=None, ru_alpha=None, max_cycles=200,
                           ru_liquefied=0.95, steps_per_cycle=200):
    """Stress-controlled cyclic simple-shear element test of the soil model: the number of
    cycles of tau = CSR sigma'_v0 sin(2 pi t) until r_u reaches `ru_liquefied` (or the degraded
    strength falls below the applied stress), for the spring nearest `depth` (default
    mid-depth) and `ru_alpha` (default the params'). Returns inf if it takes more than
    `max_cycles`."""
    _, spring_depth, g_max, gamma_refs = profile(params)
    j = len(spring_depth) // 2 if depth is None else int(np.argmin(np.abs(spring_depth - depth)))
    g, gamma_ref = g_max[j], gamma_refs[j]
    sigma = overburden(params, spring_depth[j])[1]
    alpha = params.ru_alpha if ru_alpha is None else ru_alpha
    n_exp = params.reference_strain_exponent
    spring, ru = MasingSprings(1), 0.0
    for i in range(1, int(max_cycles * steps_per_cycle) + 1):
        k, x_r = g * math.sqrt(1.0 - ru), gamma_ref * (1.0 - ru) ** n_exp
        tau = np.array([csr * sigma * math.sin(2.0 * math.pi * i / steps_per_cycle)])
        gamma = spring.deformation(tau, k, x_r)
        if not np.isfinite(gamma[0]):
            return i / steps_per_cycle                   # strength exhausted: liquefied
        spring.advance(gamma, k, x_r)
        ru = min(alpha * (spring.dissipated[0] / sigma) ** params.ru_beta, params.ru_max)
        if ru >= ru_liquefied:
            return i / steps_per_cycle
    return math.inf


def ru_alpha_for(params, csr, cycles, depth=None):
    """The alpha of the energy model for which the element test (`cycles_to_liquefaction`)
    liquefies in `cycles` cycles at `csr`: the calibration to a sand's cyclic resistance
    (e.g. the chapter 5 sand's onset of liquefaction at CSR 0.2, section 5.4)."""
    check_range('cycles', cycles, 1.0, 100.0)
    check_range('csr', csr, 0.01, 1.0)
    def gap(log_alpha):
        return math.log(cycles_to_liquefaction(
            params, csr, depth, math.exp(log_alpha), max_cycles=10 * cycles) / cycles)

    low, high = math.log(1e-3), math.log(1e3)
    if gap(high) > 0.0 or gap(low) < 0.0:
        raise ParameterError('csr', csr, f'a stress this soil liquefies in {cycles:g} cycles '
                             'for some alpha in [1e-3, 1e3] (below its strength G_max '
                             'gamma_ref, above what never liquefies)')
    return math.exp(scipy.optimize.brentq(gap, low, high, xtol=1e-3))


def cyclic_stress_ratio(a_max, depth, params, weight_laminate=None):
    """Eq. 5.1: CSR = tau_cyc / sigma'_vo = 0.65 (a_max / g) (sigma_vo / sigma'_vo)
    ((W_L + W_S) / W_S), per layer.

    a_max [m/s^2]: peak acceleration of each layer; depth [m]: the layers' depths; W_S the
    weight of the soil of one layer, W_L of its laminate (default `params.laminate_mass`)."""
    a_max, depth = np.asarray(a_max, dtype=float), np.asarray(depth, dtype=float)
    if a_max.shape != depth.shape:
        raise ParameterError('a_max', a_max.shape, f'one value per depth ({depth.shape})')
    if np.any(depth <= 0.0):
        raise ParameterError('depth', depth.tolist(), '> 0 m')
    sigma_v, sigma_ve = overburden(params, depth)
    w_s = params.saturated_density * G * params.area * params.layer_thickness
    w_l = params.laminate_mass * G if weight_laminate is None else weight_laminate
    return 0.65 * a_max / G * sigma_v / sigma_ve * (w_l + w_s) / w_s


def check_substeps(mass, stiffness, damping, fs, substeps):
    """Refuse a step too long for explicit central differences: for each mode of the linear
    system (lumped `mass` [kg], `stiffness` [N/m] and `damping` [N s/m] matrices), with
    w its frequency and zeta its modal damping, the stability limit is
    dt w (sqrt(1 + zeta^2) + zeta) < 2; kept below 1.8."""
    m = 1.0 / np.sqrt(mass)
    w2, modes = np.linalg.eigh(stiffness * np.outer(m, m))
    w = np.sqrt(np.maximum(w2, 0.0))
    zeta = np.einsum('ij,ik,kj->j', modes, damping * np.outer(m, m), modes) / \
        (2.0 * np.maximum(w, 1e-12))
    reach = w / (fs * substeps) * (np.sqrt(1.0 + zeta ** 2) + zeta)
    worst = int(np.argmax(reach))
    if reach[worst] >= 1.8:
        raise ParameterError('substeps', substeps,
                             f'>= {math.ceil(substeps * reach[worst] / 1.8)} for the mode at '
                             f'{w[worst] / 2 / math.pi:.4g} Hz (explicit integration)')


def kernel_actuator(cap=-1, proof_mass=0.0, plant=None, output=0):
    """The kernels' `actuator`: on the DOF `cap` (none if < 0), of `proof_mass` [kg], its
    accelerations the `output` of a `ds_sim.blocks.LinearPlant` of inputs (command, the cap's
    absolute acceleration) at the sub-step rate, whose state the kernel then advances (in
    place); or no `plant`: the caller steps the actuator and passes its load."""
    if plant is None:
        return np.zeros((0, 2)), np.zeros(0), np.zeros(0), cap, proof_mass
    plant.x = np.array(plant.x, dtype=float)
    return (np.hstack([plant.Ad, plant.Bd]), np.ascontiguousarray(plant.C[output]), plant.x,
            cap, proof_mass)


def kernel_piles(stiffness, soil_at, springs_at, nodes, k, x_ref, c, springs, k_face=None,
                 faces=None):
    """The kernels' `piles`: a beam of `stiffness` [N/m] on the DOFs after the column's, tied
    at the DOFs `nodes` to the soil by p-y `springs` (`MasingSprings`) of initial stiffness k
    [N/m], reference deformation x_ref [m] and dashpots c [N s/m], and beside them, of
    stiffness `k_face` [N/m] (default none), the springs that leave a gap: the soil in front
    of and behind each node, the two `faces` (`MasingSprings`); `soil_at` @ x gives the
    soil's x at the springs, `springs_at` @ r_u the column's r_u there."""
    n = len(nodes)
    k_face = np.zeros(n) if k_face is None else k_face
    front, back = faces or (MasingSprings(n, 'tanh'), MasingSprings(n, 'tanh'))
    return (np.ascontiguousarray(stiffness), _sparse(soil_at), _sparse(springs_at),
            np.asarray(nodes, dtype=np.int64), np.array([k, x_ref, c, k_face], dtype=float),
            springs.state, springs.reversals, springs.memory,
            (front.state, front.reversals, front.memory, back.state, back.reversals,
             back.memory), np.zeros(n))


def _sparse(matrix):
    """The kernels' sparse matrix: the columns and the values of each row's non-zeros (padded
    with zeros to the same number per row)."""
    width = max(1, int(np.max(np.count_nonzero(matrix, axis=1), initial=0)))
    rows = len(matrix)
    columns, weights = np.zeros((rows, width), dtype=np.int64), np.zeros((rows, width))
    for i, row in enumerate(matrix):
        nonzero = np.flatnonzero(row)
        columns[i, :len(nonzero)], weights[i, :len(nonzero)] = nonzero, row[nonzero]
    return columns, weights


class MasingSprings:
    """n hysteretic springs: backbone f = k x_r b(x / x_r) of initial stiffness k and
    reference deformation x_r (b(s) = s / (1 + |s|), the hyperbola of Hardin and Drnevich
    1972, or tanh, the API p-y curve) and the extended Masing rules (Pyke 1979): from a
    reversal the curve is the backbone scaled by 2; when it passes the reversal before (the
    point its loop closes on) it continues on the curve it had left, and on the backbone once
    it passes the mirror image of the first reversal. The reversals are kept, newest last, up
    to `MEMORY` nested ones per spring; beyond, a reversal is ignored (the spring retraces its
    curve: no hysteresis for loops that small). When the caller degrades k and x_r, the
    remembered reversals scale with them (x by the change of x_r, f by that of k x_r), so the
    curves stay similar and every loop still closes where it began: the force never jumps.
    `dissipated` is per spring the largest so far of the work done on it less its elastic
    energy f^2 / 2k: the area of every closed loop (in units of f x), never decreasing.

    The state is in arrays the compiled kernels change in place: `state` (rows x, f,
    direction, dissipated, work less elastic energy, and the k and x_r of the last step, NaN
    before the first), `reversals` (how many are remembered) and `memory` (their x and f)."""

    SHAPES = ('hyperbolic', 'tanh')
    MEMORY = 32

    def __init__(self, n, backbone='hyperbolic'):
        if backbone not in self.SHAPES:
            raise ParameterError('backbone', backbone, f'one of {list(self.SHAPES)}')
        self.shape = self.SHAPES.index(backbone)
        self.state = np.zeros((7, n))
        self.state[[_K, _X_REF]] = math.nan
        self.reversals = np.zeros(n, dtype=np.int64)
        self.memory = np.zeros((2, n, self.MEMORY))

    x = property(lambda self: self.state[_X].copy(), doc='deformations')
    f = property(lambda self: self.state[_F].copy(), doc='forces')
    direction = property(lambda self: self.state[_DIRECTION].copy(), doc='of the last move')
    dissipated = property(lambda self: self.state[_DISSIPATED].copy())

    def backbone(self, x, k, x_ref):
        """The backbone's force at a deformation x (scalars)."""
        return masing_backbone(x, k, x_ref, self.shape)

    def _per_spring(self, *values):
        return (np.array(np.broadcast_to(v, self.reversals.shape), dtype=float) for v in values)

    def deformation(self, f, k, x_ref):
        """The deformations at which the springs, moving from their present state, carry the
        forces f; NaN where f is beyond the strength k x_ref of the curve (the state is not
        changed: `advance` to the result)."""
        return masing_deformation(*self._per_spring(f, k, x_ref), self.state.copy(),
                             self.reversals.copy(), self.memory.copy(), self.MEMORY, self.shape)

    def advance(self, x, k, x_ref):
        """Forces at deformations x, with the current k and x_ref (degraded by the caller).
        The step's dissipation is measured on the curve of the previous k and x_ref: the drop
        of force when the caller degrades the spring releases stored energy, which is not
        hysteresis (counting it would feed pore pressure with its own softening)."""
        return masing_advance(*self._per_spring(x, k, x_ref), self.state, self.reversals,
                         self.memory, self.MEMORY, self.shape)


class SoilColumn:
    """The soil column, sample by sample: ``step(a_g) -> frame`` with the base acceleration
    a_g [m/s^2] held over the sample.

    Parameters
    ----------
    params : SoilParams
    fs : float
        Sample rate [Hz].
    substeps : int
        Integration steps per sample.
    nonlinear : bool
        False: linear springs of G_max, no pore pressure (the small-strain model).
    """

    def __init__(self, params, fs=1024.0, substeps=8, nonlinear=True):
        self.params = p = params
        self.fs = check_positive('fs', fs)
        if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) or \
                substeps < 1:
            raise ParameterError('substeps', substeps, 'an integer >= 1')
        self.substeps, self.nonlinear = int(substeps), nonlinear
        self.dt = 1.0 / (fs * self.substeps)
        self.depth, self.spring_depth, self.g_max, self.gamma_ref = profile(p)
        n, h, area = p.layers, p.layer_thickness, p.area
        self.mass = np.full(n, p.saturated_density * area * h + p.laminate_mass)
        self.length = np.full(n, h)
        self.length[-1] = 0.5 * h                        # the base spring spans half a layer
        self.sigma_ve0 = overburden(p, self.spring_depth)[1]
        self.area = area
        self._k0 = self.g_max * area / self.length        # small-strain spring stiffness [N/m]
        w1 = 2.0 * math.pi * self.natural_frequencies()[0]
        self.beta_rayleigh = 2.0 * p.viscous_damping / w1
        check_substeps(self.mass, self.stiffness_matrix(), self.damping_matrix(), fs, substeps)
        # the kernels' constants: per spring (rows _LENGTH ...) and the scalars (_AREA ...)
        self._springs = np.array([self.length, self.g_max, self.gamma_ref, self.sigma_ve0,
                                  self.beta_rayleigh * self._k0])
        self._scalars = np.array([area, p.reference_strain_exponent, p.ru_alpha, p.ru_beta,
                                  p.ru_max, p.laminate_friction, p.friction_velocity])
        empty = np.zeros((0, n))
        self._piles = kernel_piles(np.zeros((0, 0)), empty, empty, [], [], [], [],
                                   MasingSprings(0, 'tanh'))
        self.reset()

    # ------------------------------------------------------------------ linear model
    @staticmethod
    def _chain(k):
        """The matrix of elements k[j] joining mass j to mass j+1 (the last to the base)."""
        n = len(k)
        K = np.diag(k + np.append(0.0, k[:-1]))
        K[np.arange(n - 1), np.arange(1, n)] = K[np.arange(1, n), np.arange(n - 1)] = -k[:-1]
        return K

    def stiffness_matrix(self, g=None):
        """K [N/m] of the linear column for spring moduli `g` (default G_max); DOF top first."""
        return self._chain(self._k0 if g is None else g * self.area / self.length)

    def damping_matrix(self):
        """C [N s/m]: the stiffness-proportional damping and the laminates' friction
        linearised at its regularisation velocity (F / v_eps per interface)."""
        p = self.params
        return self._chain(self.beta_rayleigh * self._k0 +
                           p.laminate_friction / p.friction_velocity)

    def natural_frequencies(self):
        """Small-strain natural frequencies [Hz] (generalised eigenproblem K phi = w^2 M phi)."""
        m = np.sqrt(self.mass)
        w2 = np.linalg.eigvalsh(self.stiffness_matrix() / np.outer(m, m))
        return np.sqrt(w2) / (2.0 * math.pi)

    # ------------------------------------------------------------------ time stepping
    def reset(self):
        n = len(self.mass)
        self.u = np.zeros(n)                 # displacement relative to the base [m]
        self.v = np.zeros(n)
        self.ru = np.zeros(n)
        self.springs = MasingSprings(n)      # strain and stress; dissipated energy [J/m^3]
        # [J]: the work of -m a_g, the viscous dissipation, the work on the springs (and 0)
        self.energies = np.zeros(4)
        self.kernel_column = (self._springs, self._scalars, self.ru, self.springs.state,
                              self.springs.reversals, self.springs.memory)
        self._force = np.zeros(n)
        self._state = (self.u, self.v, self._force, np.zeros(n), self.mass, self.dt,
                       self.kernel_column, self._piles, kernel_actuator(), MasingSprings.MEMORY,
                       self.nonlinear, self.energies)
        elastic_forces(self.u, self._force, self.kernel_column, self._piles,
                       MasingSprings.MEMORY, self.nonlinear, self.energies)
        verlet_substeps(0, 0.0, 0.0, 0.0, *self._state)       # compiled (or cached) now

    def step(self, a_g):
        """Advance one sample with base acceleration a_g [m/s^2]; returns `frame()`."""
        verlet_substeps(self.substeps, float(a_g), 0.0, 0.0, *self._state)
        return self.frame(a_g)

    def frame(self, a_g):
        """Per layer (top first): relative displacement [m], absolute acceleration [m/s^2],
        shear stress at the interface below [Pa], r_u [-]."""
        damping = np.empty(len(self.mass))
        viscous_forces(self.v, damping, self.kernel_column, self._piles)
        return {'displacement': self.u.copy(),
                'acceleration': (self._force + damping) / self.mass,
                'shear_stress': self.springs.f, 'ru': self.ru.copy()}

    def energy(self):
        """(input, kinetic, spring work, viscous) [J] since `reset`: the work of -m a_g on the
        relative motion equals the kinetic energy plus the work done on the springs (stored
        and hysteretic) plus the viscous dissipation."""
        supplied, viscous, spring, _ = map(float, self.energies)
        return supplied, 0.5 * float(self.mass @ self.v ** 2), spring, viscous
