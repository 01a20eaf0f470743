"""The DS design off the paper's cases (issue 16): a VS mass not equal to the proof mass M_t,
non-proportional damping, n-DOF shear buildings, judged in the sampled-data loop at 1024 Hz for
both loops a design is made for (the rig's analog MTS 458 loop, and plant_sim's loop closed at
fs, `amd_sampled`) and both knob pairs of the paper."""
import math

import numpy as np
import pytest

from ds_controller.design import design_controller, fix, integrator_part, matching_error
from ds_controller.hydraulic import HydraulicGains
from ds_controller.vs import VirtualSubsystem
from ds_sim.amd import amd_linear, amd_sampled
from ds_sim.params import ParameterError

KNOBS = [(1, 0), (1, 9)]
LOOPS = ['analog', 'sampled']


def _error(amd, knobs, loop, vs, **options):
    """Matching error of the discrete design for `loop`, judged in that loop."""
    gains = HydraulicGains.from_knobs(*knobs)
    sampled = None if loop == 'analog' else amd_sampled(amd, gains, 1024.0)
    d = design_controller(amd_linear(amd, gains), vs, method='discrete', loop=sampled, **options)
    return matching_error(d, sampled=True, loop=sampled)


def shear_building(storeys, total_mass, f1_hz, zeta=0.03):
    """A shear building of unequal storey masses and stiffnesses whose storey dampers are not
    proportional to its storey springs, scaled to `total_mass` [kg] and a first mode f1."""
    mass = np.array([1.0, 0.7, 1.3, 0.85, 1.15])[:storeys]
    mass *= total_mass / mass.sum()
    stiffness = np.array([1.0, 0.8, 0.9, 0.6, 0.7])[:storeys]
    damper_factor = np.array([1.0, 2.0, 0.5, 1.5, 0.8])[:storeys]

    def storey_matrix(values):          # springs or dampers between storey i - 1 and i
        m = np.diag(values + np.append(values[1:], 0.0))
        return m - np.diag(values[1:], 1) - np.diag(values[1:], -1)

    lowest = np.min(np.linalg.eigvals(np.linalg.solve(np.diag(mass),
                                                      storey_matrix(stiffness))).real)
    stiffness *= (2 * math.pi * f1_hz) ** 2 / lowest
    dampers = 2 * zeta * np.sqrt(stiffness * mass) * damper_factor
    return VirtualSubsystem.shear_building(np.diag(mass), storey_matrix(dampers),
                                           storey_matrix(stiffness),
                                           name=f'{storeys}-storey building')


def test_the_building_is_what_it_claims(amd):
    vs = shear_building(4, 1.25 * amd.proof_mass, 3.0)
    assert vs.natural_frequencies()[0] == pytest.approx(3.0, rel=1e-9)
    assert np.sum(vs.M) == pytest.approx(1.25 * amd.proof_mass)
    assert len(set(np.round(np.diag(vs.M), 6))) == 4
    # not classically damped: C does not commute with K through M^-1
    Minv = np.linalg.inv(vs.M)
    assert np.linalg.norm(vs.C @ Minv @ vs.K - vs.K @ Minv @ vs.C) > 1e-3 * np.linalg.norm(
        vs.C @ Minv @ vs.K)


@pytest.mark.parametrize('knobs', KNOBS)
@pytest.mark.parametrize('loop', LOOPS)
@pytest.mark.parametrize('f_hz,zeta,ratio', [(3, 0.01, 0.75), (3, 0.1, 1.33), (10, 0.05, 0.8),
                                             (40, 0.01, 1.33), (40, 0.1, 0.75)])
def test_one_dof_of_any_mass_within_2_percent(amd, knobs, loop, f_hz, zeta, ratio):
    """1-DOF VS, 3-40 Hz, zeta 1-10 %, m/M_t 0.75-1.33 (corners of the range)."""
    vs = VirtualSubsystem.one_dof(f_hz, zeta, ratio * amd.proof_mass)
    assert _error(amd, knobs, loop, vs) <= 0.02


@pytest.mark.parametrize('loop', LOOPS)
@pytest.mark.parametrize('f_hz', [3, 10])
def test_a_mass_off_by_one_part_in_a_million_changes_nothing(amd, loop, f_hz):
    """The error goes continuously to its m = M_t value: within 0.05 percentage points (the
    paper's whole-controller high-pass jumps by 1.4 f_hp / f as soon as m != M_t)."""
    at_mt = _error(amd, (1, 0), loop, VirtualSubsystem.one_dof(f_hz, 0.05, amd.proof_mass))
    for ratio in (1 - 1e-6, 1 + 1e-6):
        vs = VirtualSubsystem.one_dof(f_hz, 0.05, ratio * amd.proof_mass)
        assert abs(_error(amd, (1, 0), loop, vs) - at_mt) <= 0.0005
    paper = _error(amd, (1, 0), loop, VirtualSubsystem.one_dof(f_hz, 0.05, (1 + 1e-6)
                                                               * amd.proof_mass),
                   integrators='paper')
    assert paper - at_mt > 0.5 * 1.4 * 0.1 / f_hz


@pytest.mark.parametrize('knobs', KNOBS)
@pytest.mark.parametrize('loop', LOOPS)
@pytest.mark.parametrize('storeys,ratio,f1_hz', [(2, 0.8, 6.0), (3, 1.25, 3.0), (4, 0.8, 3.0),
                                                 (5, 1.25, 6.0)])
def test_shear_buildings_of_two_to_five_storeys_within_3_percent(amd, knobs, loop, storeys,
                                                                 ratio, f1_hz):
    vs = shear_building(storeys, ratio * amd.proof_mass, f1_hz)
    assert _error(amd, knobs, loop, vs) <= 0.03


def test_the_integrator_terms_are_exact_partial_fractions():
    """H = P/s^2 + rest on a grid, with P the Taylor part of N/D (residues at s = 0)."""
    zeros, poles, gain = np.array([-3.0, -40.0 + 5j, -40.0 - 5j]), np.array([0, 0, -7, -90.0]), 2.5
    part = integrator_part(zeros, poles, gain, 1e-3)
    s = 1j * np.geomspace(0.1, 1e3, 50)
    H = gain * np.prod([s - z for z in zeros], 0) / np.prod([s - p for p in poles], 0)
    rest = np.polyval(part.rest_num, s) / np.prod([s - p for p in part.rest_poles], 0)
    np.testing.assert_allclose(np.polyval(part.residues, s) / s ** 2 + rest, H, rtol=1e-10)
    # the residue of 1/s^2 is N(0)/D(0)
    assert part.residues[-1] == pytest.approx(gain * np.prod(-zeros).real / (7.0 * 90.0))


def test_residue_fix_leaves_a_controller_without_integrators_alone():
    zeros, poles, gain = np.array([-3.0]), np.array([-7.0, -90.0]), 2.5
    part = integrator_part(zeros, poles, gain, 1e-3)
    assert part.n == 0 and len(part.residues) == 0
    np.testing.assert_allclose(part.rest_num, [2.5, 7.5])          # 2.5 (s + 3), all of it
    for integrators in ('residue', 'paper'):
        z, p, k, notes = fix(zeros, poles, gain, integrators=integrators)
        np.testing.assert_allclose(z, zeros)
        np.testing.assert_allclose(p, np.sort(poles))
        assert k == gain and notes == []


def test_residue_fix_changes_only_the_integrator_terms():
    """fixed - raw = P (HP - 1)/s^2: zero where the integrators' residues are, as w_h -> 0."""
    zeros, poles, gain = np.array([-3.0, -40.0]), np.array([0, 0, -7.0, -90.0]), 2.5
    z, p, k, notes = fix(zeros, poles, gain, highpass_hz=0.1)
    part = integrator_part(zeros, poles, gain, 1e-3)
    s = 1j * np.geomspace(0.01, 1e3, 80)
    raw = gain * np.prod([s - x for x in zeros], 0) / np.prod([s - x for x in poles], 0)
    fixed = k * np.prod([s - x for x in z], 0) / np.prod([s - x for x in p], 0)
    w_h = 2 * math.pi * 0.1
    hp = s ** 2 / (s ** 2 + 1.4 * w_h * s + w_h ** 2)
    np.testing.assert_allclose(fixed - raw, np.polyval(part.residues, s) * (hp - 1) / s ** 2,
                               rtol=1e-8, atol=1e-12 * np.max(np.abs(raw)))
    assert 'fix: residue' in notes[0] and 'partial-fraction' in notes[0]


@pytest.mark.parametrize('method', ['tf', 'discrete'])
def test_paper_fix_is_kept_and_described(amd, method):
    """Both are there and say which; the residue fix is the better one off M_t. (The tf
    route's own error in the sampled loop, a lag, is partly cancelled by the paper's
    whole-controller high-pass at 5-20 Hz, docs/design.md; judged at 3 Hz here.)"""
    vs = VirtualSubsystem.one_dof(3, 0.05, 0.8 * amd.proof_mass)
    model = amd_linear(amd, HydraulicGains.from_knobs(1, 0))
    paper = design_controller(model, vs, method=method, integrators='paper')
    residue = design_controller(model, vs, method=method)
    assert 'fix: paper' in paper.describe() and 'fix: residue' in residue.describe()
    assert matching_error(residue, sampled=True) < 0.5 * matching_error(paper, sampled=True)


def test_an_unknown_fix_is_refused_by_name(amd):
    vs = VirtualSubsystem.one_dof(5, 0.05, amd.proof_mass)
    with pytest.raises(ParameterError, match="fix.*'residue' or 'paper'"):
        design_controller(amd_linear(amd, HydraulicGains.from_knobs(1, 0)), vs,
                          integrators='whole')
