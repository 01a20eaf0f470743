"""The compiled kernels of the plants: the soil column's and the pile group's sub-steps with
their Masing rules (`ds_sim.soil`, `ds_sim.laminar_box`), and the nonlinear AMD's RK4
sub-steps with its hysteretic springs (`ds_sim.amd_nonlinear`).

Each is small arithmetic on a few dozen values, called thousands of times a second: numba
compiles it (issues 14 and 19). These functions are the only implementation; with
NUMBA_DISABLE_JIT=1 they run as plain Python, slowly, for debugging. They are all in this file
because numba's cache notices a change of the file of the function it compiled, not of the
functions that one calls. The cache is __pycache__ beside this file, or the user's cache
directory where that is read-only (NUMBA_CACHE_DIR chooses another). The blocks run their
kernels once when they are built or reset (for no sub-step), so a compile happens then, never in
their loop. They release the GIL (nogil): plant_sim's tick thread steps the plant while its
executor runs.
"""
import math

import numba
import numpy as np

_jit = numba.njit(cache=True, nogil=True)


# ---------------------------------------------------------------- soil and piles
_X, _F, _DIRECTION, _DISSIPATED, _HYSTERESIS, _K, _X_REF = range(7)   # MasingSprings.state
_LENGTH, _G_MAX, _GAMMA_REF, _SIGMA, _DAMPING = range(5)     # per spring of the column
_AREA, _N_EXP, _ALPHA, _BETA, _RU_MAX, _FRICTION, _V_EPS = range(7)   # the column's scalars
_PY_K, _PY_REF, _PY_C, _PY_FACE_K = range(4)                 # per p-y spring
_INPUT, _VISCOUS, _SOIL, _PY = range(4)                      # energies [J]


@_jit
def masing_backbone(x, k, x_ref, shape):
    """f = k x_r b(x / x_r), b(s) = s / (1 + |s|) (shape 0, hyperbolic) or tanh s (1)."""
    s = x / x_ref
    return k * x_ref * (s / (1.0 + abs(s)) if shape == 0 else math.tanh(s))


@_jit
def _inverse(y, shape):
    """b^-1(y); NaN beyond the strength (|y| >= 1)."""
    if not abs(y) < 1.0:
        return math.nan
    return y / (1.0 - abs(y)) if shape == 0 else math.atanh(y)


@_jit
def _reverse(i, new, by_force, state, count, memory, limit):
    """Spring i's memory of reversals, in place, as it moves from its state to `new` (a
    deformation, or a force if `by_force`): a reversal is pushed (ignored when `limit` are
    held: the spring retraces its curve), then the loops the move closes are unwound."""
    move = np.sign(new - state[_F if by_force else _X, i])
    c, direction = count[i], state[_DIRECTION, i]
    if move != 0.0:
        if direction != 0.0 and move != direction:
            if c == limit:
                move = direction
            else:
                memory[0, i, c], memory[1, i, c] = state[_X, i], state[_F, i]
                c += 1
        direction = move
    values = memory[1 if by_force else 0, i]
    while c >= 1:            # past the reversal before (the only one: past its mirror image)
        before = values[c - 2] if c >= 2 else -values[0]
        if not direction * (new - before) > 0.0:
            break
        c = max(c - 2, 0)
    count[i], state[_DIRECTION, i] = c, direction


@_jit
def _curve(x, k, x_ref, c, x_rev, f_rev, shape):
    """The force at x on the branch after c reversals: the backbone, or from the last reversal
    the backbone scaled by 2."""
    if c == 0:
        return masing_backbone(x, k, x_ref, shape)
    return f_rev[c - 1] + 2.0 * masing_backbone(0.5 * (x - x_rev[c - 1]), k, x_ref, shape)


@_jit
def _advance(i, x, k, x_ref, state, count, memory, limit, shape):
    """`MasingSprings.advance` of spring i; returns its force."""
    _reverse(i, x, False, state, count, memory, limit)
    c, x_rev, f_rev = count[i], memory[0, i], memory[1, i]
    k_was, x_ref_was = state[_K, i], state[_X_REF, i]
    if math.isnan(k_was) or (k == k_was and x_ref == x_ref_was):       # first, or the same
        k_was, x_ref_was = k, x_ref
        f = f_was = _curve(x, k, x_ref, c, x_rev, f_rev, shape)
    else:                      # the remembered reversals follow the degradation
        f_was = _curve(x, k_was, x_ref_was, c, x_rev, f_rev, shape)
        scale_x, scale_f = x_ref / x_ref_was, k * x_ref / (k_was * x_ref_was)
        for j in range(c):
            x_rev[j] *= scale_x
            f_rev[j] *= scale_f
        f = _curve(x, k, x_ref, c, x_rev, f_rev, shape)
    x_before, f_before = state[_X, i], state[_F, i]
    work = 0.5 * (f_was + f_before) * (x - x_before)
    stored = 0.5 * (f_was * f_was - f_before * f_before) / k_was
    state[_HYSTERESIS, i] += work - stored
    state[_DISSIPATED, i] = max(state[_DISSIPATED, i], state[_HYSTERESIS, i])
    state[_X, i], state[_F, i], state[_K, i], state[_X_REF, i] = x, f, k, x_ref
    return f


@_jit
def masing_advance(x, k, x_ref, state, count, memory, limit, shape):
    f = np.empty(x.size)
    for i in range(x.size):
        f[i] = _advance(i, x[i], k[i], x_ref[i], state, count, memory, limit, shape)
    return f


@_jit
def masing_deformation(f, k, x_ref, state, count, memory, limit, shape):
    """`MasingSprings.deformation`; changes the state passed (a copy)."""
    x = np.empty(f.size)
    for i in range(f.size):
        _reverse(i, f[i], True, state, count, memory, limit)
        c, strength = count[i], k[i] * x_ref[i]
        if c == 0:
            x[i] = x_ref[i] * _inverse(f[i] / strength, shape)
        else:
            x[i] = memory[0, i, c - 1] + 2.0 * (x_ref[i] * _inverse(
                0.5 * (f[i] - memory[1, i, c - 1]) / strength, shape))
    return x


@_jit
def _at(matrix, i, x):
    """Row i of a sparse `matrix` (`_sparse`) times x."""
    columns, weights = matrix
    total = 0.0
    for k in range(columns.shape[1]):
        total += weights[i, k] * x[columns[i, k]]
    return total


@_jit
def _spread(force, p, nodes, soil_at, n):
    """Adds to `force` the p-y springs' forces p: -p on their pile nodes, p on the n soil
    layers, interpolated (`soil_at` @ x: the soil's x at the springs)."""
    columns, weights = soil_at
    on_layer = np.zeros(n)
    for i in range(nodes.size):
        force[nodes[i]] -= p[i]
        for k in range(columns.shape[1]):
            on_layer[columns[i, k]] += weights[i, k] * p[i]
    for j in range(n):
        force[j] += on_layer[j]


@_jit
def _face(i, side, y, k, x_ref, state, count, memory, limit):
    """The force on pile node i of the soil on one side of it (side +1: the soil the pile
    pushes at positive y, -1: at negative y), a Masing spring (tanh) that can push but not
    pull. When its force would change sign the pile leaves it: the spring stops at its
    branch's deformation of zero force, the gap's face, and stays there, carrying nothing,
    until the pile comes back past it (then it reloads from the face by the Masing rules)."""
    if not side * (y - state[_X, i]) > 0.0 and not side * state[_F, i] > 0.0:
        return 0.0                                           # in the gap
    p = _advance(i, y, k, x_ref, state, count, memory, limit, 1)
    if side * p >= 0.0:
        return p
    c = count[i]                  # the branch's zero: the backbone's 0, or from the reversal
    face = 0.0 if c == 0 else memory[0, i, c - 1] + 2.0 * x_ref * _inverse(
        -0.5 * memory[1, i, c - 1] / (k * x_ref), 1)
    state[_X, i], state[_F, i] = face, 0.0
    return 0.0


@_jit
def elastic_forces(q, force, column, piles, limit, nonlinear, energy):
    """Forces on the DOFs (the soil layers top first, then the pile nodes) of the soil
    springs, the pile beam and the p-y springs at displacements q, the hysteretic states and
    r_u advanced to q (`SoilColumn`, `ds_sim.laminar_box.LaminarBox`)."""
    soil, props, ru, springs, count, memory = column
    pile_k, soil_at, springs_at, nodes, ties, py, py_count, py_memory, faces, py_force = \
        piles
    n, area, work = ru.size, props[_AREA], 0.0
    for j in range(n):                   # gamma = (u_above - u_below) / h, the base 0
        gamma = (q[j] - (q[j + 1] if j + 1 < n else 0.0)) / soil[_LENGTH, j]
        gamma_before, tau_before = springs[_X, j], springs[_F, j]
        if nonlinear:                    # degraded by r_u: G sqrt(1 - r_u), (1 - r_u)^n
            effective = 1.0 - ru[j]
            tau = _advance(j, gamma, soil[_G_MAX, j] * math.sqrt(effective),
                           soil[_GAMMA_REF, j] * effective ** props[_N_EXP],
                           springs, count, memory, limit, 0)
            energy_ratio = springs[_DISSIPATED, j] / soil[_SIGMA, j]  # as numpy: 0.5 by sqrt
            ru[j] = min(props[_ALPHA] * (math.sqrt(energy_ratio) if props[_BETA] == 0.5 else
                                         energy_ratio ** props[_BETA]), props[_RU_MAX])
        else:
            tau = soil[_G_MAX, j] * gamma
            springs[_X, j], springs[_F, j] = gamma, tau
        work += 0.5 * (tau + tau_before) * (gamma - gamma_before) * area * soil[_LENGTH, j]
    energy[_SOIL] += work
    for j in range(n):                   # spring j pulls mass j back and mass j + 1 along
        force[j] = -(springs[_F, j] * area)
        if j > 0:
            force[j] += springs[_F, j - 1] * area
    for i in range(pile_k.shape[0]):          # the beam: - K q
        bending = 0.0
        for j in range(pile_k.shape[0]):
            bending += pile_k[i, j] * q[n + j]
        force[n + i] = -bending
    work = 0.0
    front, front_count, front_memory, back, back_count, back_memory = faces
    for i in range(nodes.size):          # y = pile - soil at the node
        y = q[nodes[i]] - _at(soil_at, i, q)
        y_before, p_before = py[_X, i], py_force[i]
        if nonlinear:                    # k degraded by the local (1 - r_u)
            effective = 1.0 - _at(springs_at, i, ru)
            p = _advance(i, y, ties[_PY_K, i] * effective, ties[_PY_REF, i], py, py_count,
                         py_memory, limit, 1)
            if ties[_PY_FACE_K, i] > 0.0:     # the share that gaps: the soil on each side
                k_face = ties[_PY_FACE_K, i] * effective
                p += _face(i, 1.0, y, k_face, ties[_PY_REF, i], front, front_count,
                           front_memory, limit)
                p += _face(i, -1.0, y, k_face, ties[_PY_REF, i], back, back_count,
                           back_memory, limit)
        else:
            p = (ties[_PY_K, i] + ties[_PY_FACE_K, i]) * y
            py[_X, i], py[_F, i] = y, p
        py_force[i] = p
        work += 0.5 * (p + p_before) * (y - y_before)
    energy[_PY] += work
    _spread(force, py_force, nodes, soil_at, n)


@_jit
def viscous_forces(v, force, column, piles):
    """Damping forces on the DOFs at velocities v, into `force`: the p-y dashpots, and in the
    soil -beta K_0 dv (stiffness-proportional on the small-strain stiffness) and the
    laminates' friction F tanh(dv / v_eps) per interface."""
    soil, props = column[0], column[1]
    soil_at, nodes, ties = piles[1], piles[3], piles[4]
    force[:] = 0.0
    dashpot = np.empty(nodes.size)
    for i in range(nodes.size):
        dashpot[i] = ties[_PY_C, i] * (v[nodes[i]] - _at(soil_at, i, v))
    _spread(force, dashpot, nodes, soil_at, soil.shape[1])
    pulled = 0.0                         # the interface above's force on this layer
    for j in range(soil.shape[1]):
        dv = v[j] - (v[j + 1] if j + 1 < soil.shape[1] else 0.0)
        interface = soil[_DAMPING, j] * dv
        if props[_FRICTION] != 0.0:
            interface += props[_FRICTION] * math.tanh(dv / props[_V_EPS])
        force[j] += -interface + pulled if j > 0 else -interface
        pulled = interface


@_jit
def verlet_substeps(steps, a_g, command, cap_load, q, v, elastic, accel, mass, dt, column,
                    piles, actuator, limit, nonlinear, energy):
    """`steps` explicit central-difference (velocity Verlet) steps of
    m q'' = F(q) + F_v(q') + load, load = -m a_g held, and on the DOF `cap` of the `actuator`
    (`kernel_actuator`) the reaction of its proof mass, -M_t a_proof: of its linear model,
    stepped first with `command` and the cap's acceleration of the step before, or without
    one -`cap_load`, held. q, v, `elastic` (F at q) and `accel` (the absolute accelerations)
    change in place; the work of the load and the viscous dissipation add to `energy`."""
    ab, output, x, cap, proof_mass = actuator
    n, states = q.size, x.size
    load, damping, v_half, dq = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    xu = np.empty(states + 2)
    for i in range(n):
        load[i] = -mass[i] * a_g
    for _ in range(steps):
        if cap >= 0:
            if states > 0:               # x <- [A_d B_d] [x; command, a_cap]
                xu[:states], xu[states], xu[states + 1] = x, command, accel[cap]
                for i in range(states):
                    x[i] = 0.0
                    for j in range(states + 2):
                        x[i] += ab[i, j] * xu[j]
                cap_load = proof_mass * _at((np.arange(states).reshape(1, -1),
                                             output.reshape(1, -1)), 0, x)
            load[cap] = -mass[cap] * a_g - cap_load
        viscous_forces(v, damping, column, piles)
        for i in range(n):
            v_half[i] = v[i] + 0.5 * dt * (elastic[i] + damping[i] + load[i]) / mass[i]
            moved = q[i] + dt * v_half[i]
            dq[i], q[i] = moved - q[i], moved
        elastic_forces(q, elastic, column, piles, limit, nonlinear, energy)
        viscous_forces(v_half, damping, column, piles)
        supplied, dissipated = 0.0, 0.0
        for i in range(n):
            total = elastic[i] + damping[i] + load[i]
            v[i] = v_half[i] + 0.5 * dt * total / mass[i]
            accel[i] = total / mass[i] + a_g
            supplied += load[i] * dq[i]
            dissipated -= damping[i] * dq[i]
        energy[_INPUT] += supplied
        energy[_VISCOUS] += dissipated


# ---------------------------------------------------------------- the nonlinear AMD
# The RK4 sub-steps of `ds_sim.amd_nonlinear.AMDNonlinear`, for every `Mechanics`. The
# arguments after the state z, the held inputs (uc, w), the sub-step h and their number
# (`AMDNonlinear._kernel_arguments` builds them):
# - `hyd`, the actuator's constants `AMD_CONSTANTS`;
# - `mech` = (A, b, g, e): the mechanics in first-order form [q; q']' = A [q; q'] + b F_act +
#   g w, the stroke x = e . q;
# - `springs` = (gain, R, f0, kt, d0, k, x_ref, state, count, memory): the hysteretic springs
#   on d = R q (a `MasingSprings`' arrays, its initial stiffnesses k and references x_ref),
#   whose force over a sub-step is f0 + kt (d - d0), linearised about its start (kt the chord
#   stiffness of the sub-step before), entering q'' through -gain (= -M^-1 R^T); none: empty;
# - `outputs` = (Y, y_w): y = Y [q; q'; q''; dP] + y_w w.
AMD_CONSTANTS = ('piston_area', 'bulk_modulus', 'leakage', 'mid_volume', 'min_volume',
                 'supply_pressure', 'return_pressure', 'transition_pressure_squared',
                 'inverse_full_opening', 'half_saturation_order', 'minus_inverse_order',
                 'four_underlap_squared', 'half_valve_coefficient_per_scale', 'alpha_s',
                 'friction_force', 'inverse_friction_velocity', 'stop_position',
                 'stop_stiffness', 'stop_damping_coefficient')      # `hyd`, in this order
(_H_AP, _H_KAPPA, _H_LEAKAGE, _H_V_MID, _H_V_MIN, _H_P_S, _H_P_R, _H_PT2, _H_INV_U,
 _H_HALF_N, _H_INV_N, _H_C4, _H_KVN, _H_ALPHA, _H_F_C, _H_INV_VEPS, _H_X_STOP, _H_K_STOP,
 _H_C_STOP) = range(len(AMD_CONSTANTS))


@_jit
def _actuator(x, xd, p1, p2, s, uc, hyd):
    """The hydraulic actuator (eq. 3.4, 3.6a): (P_1', P_2', spool', F_act) from the stroke x
    [m], its rate [m/s], the chamber pressures [Pa], the spool and the clipped command [V]."""
    v1 = max(hyd[_H_V_MID] + hyd[_H_AP] * x, hyd[_H_V_MIN])
    v2 = max(hyd[_H_V_MID] - hyd[_H_AP] * x, hyd[_H_V_MIN])
    # a_o(+-s) = (big +- sig)/(2N), sig the stroke-limited spool (orifice_opening)
    r = s * hyd[_H_INV_U]
    sig = s * (1.0 + (r * r) ** hyd[_H_HALF_N]) ** hyd[_H_INV_N]
    big = math.sqrt(sig * sig + hyd[_H_C4])
    # regularised roots r(dP) of the four port drops (port_flow)
    pt2 = hyd[_H_PT2]
    d = hyd[_H_P_S] - p1
    r_s1 = d * (d * d + pt2) ** -0.25
    d = p1 - hyd[_H_P_R]
    r_1r = d * (d * d + pt2) ** -0.25
    d = hyd[_H_P_S] - p2
    r_s2 = d * (d * d + pt2) ** -0.25
    d = p2 - hyd[_H_P_R]
    r_2r = d * (d * d + pt2) ** -0.25
    # valve flows into chambers 1 and 2 (eq. 3.1), leakage, piston displacement
    q1 = hyd[_H_KVN] * (big * (r_s1 - r_1r) + sig * (r_s1 + r_1r))
    q2 = hyd[_H_KVN] * (big * (r_s2 - r_2r) - sig * (r_s2 + r_2r))
    leak = hyd[_H_LEAKAGE] * (p1 - p2)
    disp = hyd[_H_AP] * xd
    force = hyd[_H_AP] * (p1 - p2)
    if hyd[_H_F_C] != 0.0:
        force -= hyd[_H_F_C] * math.tanh(xd * hyd[_H_INV_VEPS])
    xs = hyd[_H_X_STOP]
    if x > xs:
        stop = hyd[_H_K_STOP] * (x - xs) + hyd[_H_C_STOP] * xd
        if stop > 0.0:
            force -= stop
    elif x < -xs:
        stop = hyd[_H_K_STOP] * (-xs - x) - hyd[_H_C_STOP] * xd
        if stop > 0.0:
            force += stop
    kappa = hyd[_H_KAPPA]
    return (kappa / v1 * (q1 - leak - disp), kappa / v2 * (q2 + leak + disp),
            hyd[_H_ALPHA] * (uc - s), force)


@_jit
def amd_derivative(z, uc, w, hyd, mech, springs, out):
    """The right-hand side of the AMD's state z = [q; q'; P_1; P_2; spool] into `out`."""
    A, b, g, e = mech
    gain, R, f0, kt, d0 = springs[:5]
    n = e.size
    x, xd = 0.0, 0.0
    for i in range(n):
        x += e[i] * z[i]
        xd += e[i] * z[n + i]
    dp1, dp2, ds, force = _actuator(x, xd, z[2 * n], z[2 * n + 1], z[2 * n + 2], uc, hyd)
    for i in range(2 * n):
        total = b[i] * force + g[i] * w
        for j in range(2 * n):
            total += A[i, j] * z[j]
        out[i] = total
    for k in range(f0.size):
        d = 0.0
        for j in range(n):
            d += R[k, j] * z[j]
        f = f0[k] + kt[k] * (d - d0[k])
        for i in range(n):
            out[n + i] -= gain[i, k] * f
    out[2 * n], out[2 * n + 1], out[2 * n + 2] = dp1, dp2, ds


@_jit
def amd_springs(z, springs, limit, first):
    """The AMD's hysteretic springs moved to the deformations d = R q of the state z: their
    forces into f0 and deformations into d0 and, unless `first`, the chord stiffness of the
    move into kt (within [0, k]), for the next sub-step's linearised force."""
    R, f0, kt, d0, k, x_ref, state, count, memory = springs[1:]
    for i in range(f0.size):
        d = 0.0
        for j in range(R.shape[1]):
            d += R[i, j] * z[j]
        f = _advance(i, d, k[i], x_ref[i], state, count, memory, limit, 0)
        if not first:
            move = d - d0[i]
            if abs(move) > 1e-12 * x_ref[i]:
                kt[i] = min(max((f - f0[i]) / move, 0.0), k[i])
        f0[i], d0[i] = f, d


@_jit
def amd_substeps(z, uc, w, h, steps, hyd, mech, springs, limit, outputs, y):
    """`steps` RK4 sub-steps of length h of the AMD's state z (in place), inputs held, the
    springs moved after each; then the outputs at z into y. False if z is no longer finite."""
    size = z.size
    k1, k2, k3, k4, zk = (np.empty(size), np.empty(size), np.empty(size), np.empty(size),
                          np.empty(size))
    hh, h6 = 0.5 * h, h / 6.0
    for _ in range(steps):
        amd_derivative(z, uc, w, hyd, mech, springs, k1)
        for i in range(size):
            zk[i] = z[i] + hh * k1[i]
        amd_derivative(zk, uc, w, hyd, mech, springs, k2)
        for i in range(size):
            zk[i] = z[i] + hh * k2[i]
        amd_derivative(zk, uc, w, hyd, mech, springs, k3)
        for i in range(size):
            zk[i] = z[i] + h * k3[i]
        amd_derivative(zk, uc, w, hyd, mech, springs, k4)
        for i in range(size):
            z[i] += h6 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
        if springs[2].size:
            amd_springs(z, springs, limit, False)
    finite = True
    for i in range(size):
        if not math.isfinite(z[i]):
            finite = False
    amd_derivative(z, uc, w, hyd, mech, springs, k1)
    Y, y_w = outputs
    n = mech[3].size
    dp = z[2 * n] - z[2 * n + 1]
    for r in range(y.size):
        total = Y[r, 3 * n] * dp + y_w[r] * w
        for j in range(2 * n):
            total += Y[r, j] * z[j]
        for j in range(n):
            total += Y[r, 2 * n + j] * k1[n + j]
        y[r] = total
    return finite
