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
is checked against every mode at the start (`check_substeps`).
"""
import dataclasses
import math

import numpy as np
import scipy.optimize

from .params import ParameterError, TestbedSection, check_nonnegative, check_positive, check_range
from .units import G

__all__ = ['SoilParams', 'SoilColumn', 'profile', 'MasingSprings', 'check_substeps',
           'cyclic_stress_ratio', 'cycles_to_liquefaction', 'ru_alpha_for', 'overburden',
           'verlet_step', 'G']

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
    gap = lambda log_alpha: math.log(cycles_to_liquefaction(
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


def verlet_step(x, v, elastic, load, mass, dt, restoring, viscous):
    """One explicit central-difference (velocity Verlet) step of m x'' = F(x) + F_v(v) + load
    with `load` held: `elastic` is F at x, `restoring(x)` F at a new x (advancing any
    hysteresis), `viscous(v)` F_v. Returns the new x, v and F, the total force on the masses at
    the new x, the work of the load and the viscous dissipation over the step [J]."""
    v_half = v + 0.5 * dt * (elastic + viscous(v) + load) / mass
    x_new = x + dt * v_half
    dx = x_new - x
    elastic = restoring(x_new)
    damping = viscous(v_half)
    total = elastic + damping + load
    return (x_new, v_half + 0.5 * dt * total / mass, elastic, total, float(load @ dx),
            -float(damping @ dx))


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


class MasingSprings:
    """n hysteretic springs, vectorised: backbone f = k x_r b(x / x_r) of initial stiffness k
    and reference deformation x_r (b(s) = s / (1 + |s|), the hyperbola of Hardin and Drnevich
    1972, or tanh, the API p-y curve) and the extended Masing rules (Pyke 1979): from a
    reversal the curve is the backbone scaled by 2; when it passes the reversal before (the
    point its loop closes on) it continues on the curve it had left, and on the backbone once
    it passes the mirror image of the first reversal. The reversals are kept, newest last, up
    to `MEMORY` nested ones per spring; beyond, a reversal is ignored (the spring retraces its
    curve: no hysteresis for loops that small). When the caller degrades k and x_r, the
    remembered reversals scale with them (x by the change of x_r, f by that of k x_r), so the
    curves stay similar and every loop still closes where it began: the force never jumps.
    `dissipated` is per spring the largest so far of the work done on it less its elastic
    energy f^2 / 2k: the area of every closed loop (in units of f x), never decreasing."""

    SHAPES = {'hyperbolic': (lambda s: s / (1.0 + np.abs(s)), lambda y: y / (1.0 - np.abs(y))),
              'tanh': (np.tanh, np.arctanh)}
    MEMORY = 32

    def __init__(self, n, backbone='hyperbolic'):
        if backbone not in self.SHAPES:
            raise ParameterError('backbone', backbone, f'one of {sorted(self.SHAPES)}')
        self._shape, self._inverse = self.SHAPES[backbone]
        self.x, self.f = np.zeros(n), np.zeros(n)
        self.direction = np.zeros(n)
        self.reversals = np.zeros(n, dtype=int)        # how many are remembered
        self._x_rev = np.zeros((n, self.MEMORY))
        self._f_rev = np.zeros((n, self.MEMORY))
        self._rows = np.arange(n)
        self.dissipated = np.zeros(n)
        self._hysteresis = np.zeros(n)                 # work less the elastic energy f^2/2k
        self._params = None                            # k, x_ref of the last step

    def backbone(self, x, k, x_ref):
        return k * x_ref * self._shape(x / x_ref)

    def set_linear(self, x, k):
        """Linear springs of stiffness k (no history): f = k x."""
        self.x, self.f = x, k * x
        return self.f

    def _memory(self, new, current, by_force):
        """The reversal memory after moving from `current` to `new` (deformations, or forces
        if `by_force`): (count, direction, x_rev, f_rev), the state left untouched."""
        count, rows = self.reversals.copy(), self._rows
        move = np.sign(new - current)
        reversing = (move != 0.0) & (self.direction != 0.0) & (move != self.direction)
        ignored = reversing & (count == self.MEMORY)   # retrace the curve, same direction
        reversing &= ~ignored
        x_rev, f_rev = self._x_rev, self._f_rev
        if reversing.any():
            x_rev, f_rev = x_rev.copy(), f_rev.copy()
            at = rows[reversing], count[reversing]
            x_rev[at], f_rev[at] = self.x[reversing], self.f[reversing]
            count[reversing] += 1
        direction = np.where((move != 0.0) & ~ignored, move, self.direction)
        values = f_rev if by_force else x_rev
        for _ in range(self.MEMORY // 2 + 1):          # unwind the loops the move closes
            before = np.where(count >= 2, values[rows, np.maximum(count - 2, 0)],
                              -values[rows, 0])        # one reversal: its mirror image
            passed = (count >= 1) & (direction * (new - before) > 0.0)
            if not passed.any():
                break
            count = np.where(passed, np.maximum(count - 2, 0), count)
        return count, direction, x_rev, f_rev

    def _branch(self, x, k, x_ref, count, x_rev, f_rev):
        last = np.maximum(count - 1, 0)
        x0, f0 = x_rev[self._rows, last], f_rev[self._rows, last]
        masing = f0 + 2.0 * self.backbone(0.5 * (x - x0), k, x_ref)
        return np.where(count == 0, self.backbone(x, k, x_ref), masing)

    def deformation(self, f, k, x_ref):
        """The deformations at which the springs, moving from their present state, carry the
        forces f; NaN where f is beyond the strength k x_ref of the curve (the state is not
        changed: `advance` to the result)."""
        count, _, x_rev, f_rev = self._memory(f, self.f, by_force=True)
        last = np.maximum(count - 1, 0)
        x0, f0 = x_rev[self._rows, last], f_rev[self._rows, last]
        inverse = lambda y: x_ref * self._inverse(np.where(np.abs(y) < 1.0, y, np.nan))
        with np.errstate(invalid='ignore'):
            return np.where(count == 0, inverse(f / (k * x_ref)),
                            x0 + 2.0 * inverse(0.5 * (f - f0) / (k * x_ref)))

    def advance(self, x, k, x_ref):
        """Forces at deformations x, with the current k and x_ref (degraded by the caller).
        The step's dissipation is measured on the curve of the previous k and x_ref: the drop
        of force when the caller degrades the spring releases stored energy, which is not
        hysteresis (counting it would feed pore pressure with its own softening)."""
        count, self.direction, x_rev, f_rev = self._memory(x, self.x, by_force=False)
        self.reversals = count
        k_was, x_ref_was = (k, x_ref) if self._params is None else self._params
        f_was = self._branch(x, k_was, x_ref_was, count, x_rev, f_rev)
        if self._params is not None:       # the memory follows the degradation (similar curves)
            scale_x = np.broadcast_to(x_ref / x_ref_was, count.shape)[:, None]
            scale_f = np.broadcast_to(k * x_ref / (k_was * x_ref_was), count.shape)[:, None]
            x_rev, f_rev = x_rev * scale_x, f_rev * scale_f
        self._x_rev, self._f_rev = x_rev, f_rev
        f = self._branch(x, k, x_ref, count, x_rev, f_rev)
        work = 0.5 * (f_was + self.f) * (x - self.x)
        stored = 0.5 * (f_was ** 2 - self.f ** 2) / k_was
        self._hysteresis += work - stored
        self.dissipated = np.maximum(self.dissipated, self._hysteresis)
        self.x, self.f, self._params = x, f, (k, x_ref)
        return f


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
        self.energy_input = 0.0              # work of the inertial load -m a_g [J]
        self.energy_viscous = 0.0            # dissipated by the viscous damping [J]
        self.energy_spring = 0.0             # work done on the springs [J]
        self._force = self._restoring(self.u)

    @staticmethod
    def _across(x):
        """Per spring: x of the mass above it minus x of the mass below (the base: 0)."""
        return x - np.append(x[1:], 0.0)

    @staticmethod
    def _on_masses(spring_force):
        """Forces on the masses [N] of the springs' forces: spring j pulls mass j back and
        mass j+1 forward."""
        force = -spring_force
        force[1:] += spring_force[:-1]
        return force

    def _restoring(self, u):
        """Spring forces on the masses for displacements u; the springs' states (reversals,
        dissipated energy, r_u, work) are advanced to this strain."""
        gamma = self._across(u) / self.length
        springs = self.springs
        gamma_before, tau_before = springs.x, springs.f
        if not self.nonlinear:
            tau = springs.set_linear(gamma, self.g_max)
        else:
            p = self.params
            effective = 1.0 - self.ru
            tau = springs.advance(gamma, self.g_max * np.sqrt(effective),
                                  self.gamma_ref * effective ** p.reference_strain_exponent)
            self.ru = np.minimum(p.ru_alpha * (springs.dissipated / self.sigma_ve0)
                                 ** p.ru_beta, p.ru_max)
        self.energy_spring += float(np.sum(0.5 * (tau + tau_before) * (gamma - gamma_before)
                                           * self.area * self.length))
        return self._on_masses(tau * self.area)

    def step(self, a_g):
        """Advance one sample with base acceleration a_g [m/s^2]; returns `frame()`."""
        m, dt = self.mass, self.dt
        load = -m * a_g
        for _ in range(self.substeps):
            self.u, self.v, self._force, _, supplied, dissipated = verlet_step(
                self.u, self.v, self._force, load, m, dt, self._restoring, self._viscous)
            self.energy_input += supplied
            self.energy_viscous += dissipated
        return self.frame(a_g)

    def _viscous(self, v):
        """Damping forces on the masses: -beta K_0 v (stiffness-proportional on the
        small-strain stiffness) and the laminates' friction, F tanh(dv / v_eps) per interface."""
        dv = self._across(v)
        p = self.params
        return self._on_masses(self.beta_rayleigh * self._k0 * dv +
                               p.laminate_friction * np.tanh(dv / p.friction_velocity))

    def frame(self, a_g):
        """Per layer (top first): relative displacement [m], absolute acceleration [m/s^2],
        shear stress at the interface below [Pa], r_u [-]."""
        accel = (self._force + self._viscous(self.v)) / self.mass
        return {'displacement': self.u.copy(), 'acceleration': accel.copy(),
                'shear_stress': self.springs.f.copy(), 'ru': self.ru.copy()}

    def energy(self):
        """(input, kinetic, spring work, viscous) [J] since `reset`: the work of -m a_g on the
        relative motion equals the kinetic energy plus the work done on the springs (stored
        and hysteretic) plus the viscous dissipation."""
        kinetic = 0.5 * float(self.mass @ self.v ** 2)
        return self.energy_input, kinetic, self.energy_spring, self.energy_viscous
