"""Laminar box (issue 6): the pile group against closed forms, the small-strain limit, the
energy balance with the AMD on the cap, the system's softening after shaking, the pile-soil
gap, and the plant as plant_sim runs it."""
import csv
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from ds_sim.amd import AMDParams
from ds_sim.laminar_box import LaminarBox, PileParams, api_sand_coefficients
from ds_sim.params import ParameterError
from ds_sim.soil import G, SoilParams, elastic_forces
from ds_sim.channels import PLANT_CHANNELS
from ds_sim.testbed import TestbedPlant as Plant
from ds_testbed.build import build_plant, sensor_channels
from ds_testbed.bag import check_bag, read_bag
from ds_testbed.report import ds_metrics
from ds_testbed.runner import run_scenario
from ds_testbed import sfsi
from helpers import ds_test, short_free_vibration, uncompiled

FS = 1024.0
REPO = Path(__file__).resolve().parent.parent


def _box(**pile):
    return LaminarBox(SoilParams(), PileParams(**pile), AMDParams(), FS, substeps=12)


def test_api_sand_coefficients_match_the_api_chart():
    """API RP 2A-WSD Fig. 6.8.6-1 at phi' = 30 deg: C1 = 1.9, C2 = 2.7, C3 = 28 (read from
    the chart); at 35 deg: 3.0, 3.4, 50."""
    assert api_sand_coefficients(30.0) == pytest.approx((1.9, 2.7, 28.0), rel=0.05)
    assert api_sand_coefficients(35.0) == pytest.approx((3.0, 3.4, 50.0), rel=0.08)


@pytest.mark.parametrize('element, tolerance', [(0.0508, 0.01), (0.1524, 0.04)])
def test_fixed_head_pile_stiffness_matches_reese_and_matlock(element, tolerance):
    """A long pile in a Winkler soil of modulus E_py = k z, head fixed against rotation at the
    surface: y = 0.93 P T^3 / EI, T = (EI / k)^(1/5) (Reese and Matlock 1956). The model's
    static cap stiffness with the soil held still, the group as n piles of n k."""
    pile = PileParams(element_length=element, length=3.048)
    box = LaminarBox(SoilParams(), pile, AMDParams(), FS, substeps=100)
    K = box.linear_matrices()[0]
    nodes = np.arange(box.cap, len(box.mass))
    load = np.zeros(len(nodes))
    load[0] = 1.0
    head = np.linalg.solve(K[np.ix_(nodes, nodes)], load)[0]
    ei, k = pile.youngs_modulus * pile.second_moment, pile.subgrade_modulus
    T = (ei / k) ** 0.2
    assert pile.embedment / T > 5.0                        # a long pile
    assert 1.0 / head == pytest.approx(pile.count * ei / (0.93 * T ** 3), rel=tolerance)


def _run(box, valve, a_g):
    return np.array([box.step((u, a)) for u, a in zip(valve, a_g)])


def test_tiny_input_nonlinear_equals_linear():
    t = np.arange(2048) / FS
    a_g = 1e-5 * G * np.sin(2 * math.pi * 3.0 * t)
    valve = 1e-4 * np.sin(2 * math.pi * 5.0 * t)
    lin = LaminarBox(SoilParams(), PileParams(), AMDParams(), FS, 12, nonlinear=False)
    non = _box()
    cap = lin.output_names.index('cap_accel')
    y_lin, y_non = _run(lin, valve, a_g), _run(non, valve, a_g)
    assert np.max(np.abs(y_non[:, cap] - y_lin[:, cap])) <= 1e-3 * np.max(np.abs(y_lin[:, cap]))


@pytest.mark.parametrize('amd_fidelity, gap_drag', [('linear', 1.0), ('nonlinear', 1.0),
                                                     ('linear', 0.3)],
                         ids=['linear', 'nonlinear', 'linear-gap'])
def test_energy_balance_with_the_amd_driving_the_cap(amd_fidelity, gap_drag):
    """0.1 g at 3 Hz under the box and the AMD driven by a 4 Hz valve command: the work of the
    base's inertial load and of the AMD on the cap equals the kinetic energy plus the work on
    the soil springs, the piles and the p-y springs plus the viscous dissipation; with the
    pile-soil gap too, once it has opened."""
    box = LaminarBox(SoilParams(), PileParams(gap_drag=gap_drag), AMDParams(), FS, 12,
                     amd_fidelity=amd_fidelity)
    t = np.arange(int(4 * FS)) / FS
    _run(box, 0.5 * np.sin(2 * math.pi * 4.0 * t), 0.1 * G * np.sin(2 * math.pi * 3.0 * t))
    supplied, kinetic, spring, viscous = box.energy()
    assert supplied > 0.0 and viscous > 0.0 and box.py_springs.dissipated.sum() > 0.0
    assert (box.gap_width().max() > 1e-4) == (gap_drag < 1.0)
    assert kinetic + spring + viscous == pytest.approx(supplied, rel=1e-3)


def test_a_gap_opens_where_the_soil_yields_and_the_pile_crosses_it_against_the_drag():
    """One p-y node's soil held still: the pile pushed to +y_1 and back to 0 leaves a gap
    behind it from 0 to its face, the Masing branch's zero (the plastic deformation of the
    soil in front); inside the gap the spring's force is the drag's alone, C_d of the curve
    without a gap (the same path through the box without a gap), the two faces pushing only
    away from the gap; past the face the force is again the whole curve's."""
    curves = {}
    for drag in (1.0, 0.3):
        box = _box(gap_drag=drag)
        node = 4                                          # the 5th p-y node, 0.6 m deep
        force = np.zeros(len(box.mass))
        path = np.concatenate([np.linspace(0.0, 3e-3, 301), np.linspace(3e-3, 0.0, 301)[1:],
                               np.linspace(0.0, 4e-3, 401)[1:]])
        piles, p = box._state[7], []       # the kernels' piles, the p-y forces their last
        for y in path:
            box.q[:] = 0.0
            box.q[box._py_nodes[node]] = y
            elastic_forces(box.q, force, box.column.kernel_column, piles,
                           box.py_springs.MEMORY, True, box.energies)
            p.append(piles[-1][node])
            if drag < 1.0 and y == 0.0 and len(p) == 601:
                gap = box.gap_width()[node]
        curves[drag] = np.array(p)
    with_gap, without = curves[0.3], curves[1.0]
    k, x_ref = box._py_k[node], box._py_ref[node]
    # the face: where the branch from (3 mm, p_1) of the whole spring falls to zero
    p_1 = without[300]
    face = 3e-3 + 2.0 * x_ref * math.atanh(-0.5 * p_1 / (k * x_ref))
    assert 0.2e-3 < face < 3e-3 and gap == pytest.approx(face, rel=1e-6)
    back = slice(301, 601)                               # 3 mm back to 0
    in_gap = back.start + np.flatnonzero(path[back] < face - 1e-5)
    np.testing.assert_allclose(with_gap[in_gap], 0.3 * without[in_gap], rtol=1e-9,
                               atol=1e-12 * p_1)
    assert np.all(without[in_gap] < 0.0)                 # no gap: the soil behind pulls
    reloaded = 601 + np.flatnonzero(path[601:] > 3e-3)   # past the outer curve's reversal
    np.testing.assert_allclose(with_gap[reloaded], without[reloaded], rtol=1e-9)


def test_gap_drag_out_of_range_is_refused_by_name():
    for drag in (0.0, 1.5, math.nan):
        with pytest.raises(ParameterError, match="'gap_drag'"):
            PileParams(gap_drag=drag)


def test_twelve_substeps_are_accurate():
    """The default 12 sub-steps at 1024 Hz against 48: cap and top-layer accelerations within
    0.5 % of their peaks over 2 s of base shaking and AMD drive (nonlinear soil)."""
    t = np.arange(int(2 * FS)) / FS
    a_g, valve = 0.1 * G * np.sin(2 * math.pi * 3.0 * t), 0.5 * np.sin(2 * math.pi * 4.0 * t)
    runs = [_run(LaminarBox(SoilParams(), PileParams(), AMDParams(), FS, n), valve, a_g)
            for n in (12, 48)]
    names = _box().output_names
    for name in ('cap_accel', 'soil_accel_76mm'):
        coarse, fine = (y[:, names.index(name)] for y in runs)
        assert np.max(np.abs(coarse - fine)) <= 5e-3 * np.max(np.abs(fine))


def _ring_down_frequency(box, cap):
    """Kick the cap with a 20 ms valve pulse and return the zero-crossing frequency [Hz] of
    the cap acceleration over the next 2 s."""
    valve = np.zeros(int(2.5 * FS))
    valve[:int(0.02 * FS)] = 2.0
    accel = _run(box, valve, np.zeros_like(valve))[int(0.2 * FS):, cap]
    crossings = np.flatnonzero(np.diff(np.signbit(accel)))
    return (len(crossings) - 1) / 2.0 / ((crossings[-1] - crossings[0]) / FS)


def test_system_frequency_drops_after_strong_shaking():
    """The cap's free-vibration frequency before and after 10 s of 0.2 g at 3 Hz: at least 4 %
    lower after (pore pressure has softened the soil and the p-y springs)."""
    box = _box()
    cap = box.output_names.index('cap_accel')
    before = _ring_down_frequency(box, cap)
    t = np.arange(int(10 * FS)) / FS
    _run(box, np.zeros_like(t), 0.2 * G * np.sin(2 * math.pi * 3.0 * t))
    after = _ring_down_frequency(box, cap)
    assert max(box.column.ru) > 0.2
    assert after < 0.96 * before
    assert 0.5 * box.natural_frequencies()[0] < before < 1.5 * box.natural_frequencies()[0]


def test_a_gap_that_opens_in_strong_shaking_lowers_the_system_frequency_much_more():
    """config/sfsi_free_vibration.yaml shortened to one shaking of 2 s at 0.2 g between two
    kicks of the cap, in process, with the pile-soil gap of the scenario (C_d 0.3) and
    without: the first mode of the cap's ring-down (`sfsi.run_free_vibrations`, two modes
    fitted) falls by more than 8 % with the gap, by less than 5 % without, and at least three
    times as much with it (measured: 11.6 % and 1.9 %); before the shaking the two agree
    within 1 %."""
    frequencies = {}
    for drag in (1.0, 0.3):
        data = short_free_vibration(2.0, 1.5, 2.0, ((0.3, 3.375), (0.0, 1.575)), 3e-4)
        data['plant_sim']['ros__parameters']['pile.gap_drag'] = drag
        result = run_scenario(data)
        assert result.status == 'finished', result.reason
        rings = sfsi.run_free_vibrations(sfsi.sfsi_run(result, f'gap_drag {drag}'))
        frequencies[drag] = [ring.fit.frequency_hz for ring in rings]
    (before, after), (gap_before, gap_after) = frequencies[1.0], frequencies[0.3]
    assert gap_before == pytest.approx(before, rel=0.01)
    assert after / before > 0.95 and gap_after / gap_before < 0.92
    assert 1.0 - gap_after / gap_before > 3.0 * (1.0 - after / before)


UNCOMPILED = """
import sys
import numpy as np
from ds_sim.amd import AMDParams
from ds_sim.laminar_box import LaminarBox, PileParams
from ds_sim.soil import SoilParams
box = LaminarBox(SoilParams(), PileParams(gap_drag={gap_drag}), AMDParams(), 1024.0, 12)
np.save(sys.argv[2], np.array([box.step(u) for u in np.load(sys.argv[1])]))
"""


@pytest.mark.process
@pytest.mark.parametrize('gap_drag', [1.0, 0.3], ids=['no-gap', 'gap'])
def test_the_kernels_uncompiled_compute_the_same_numbers(tmp_path, gap_drag):
    """The compiled kernels are their Python source: run uncompiled (NUMBA_DISABLE_JIT=1, in
    a process of its own), 48 samples of 1 g at 50 Hz under the box and the AMD driven at
    40 Hz (reversals in every spring) give the compiled kernels' outputs, without and with
    the pile-soil gap."""
    t = np.arange(48) / FS
    inputs = np.column_stack([2.0 * np.sin(2 * math.pi * 40.0 * t),
                              G * np.sin(2 * math.pi * 50.0 * t)])
    np.testing.assert_array_equal(uncompiled(UNCOMPILED.format(gap_drag=gap_drag), inputs,
                                             tmp_path), _run(_box(gap_drag=gap_drag), *inputs.T))


def test_plant_sim_frame_names_every_channel_by_depth():
    plant = build_plant({'plant': 'laminar_box', 'fidelity': 'linear', 'fs': FS,
                         'servovalve': True, 'substeps': 12, 'seed': 0}, {})
    n = SoilParams().layers
    assert len(plant.channels) == len(set(plant.channels)) == \
        len(PLANT_CHANNELS['laminar_box']) + 4 * n
    assert 'soil_accel_76mm' in plant.channels and 'soil_ru_4686mm' in plant.channels
    frame = plant.step(0.1, 0.5, 0.5)
    assert frame[plant.channels.index('table_accel')] == 0.5
    assert frame[plant.channels.index('load_cell')] == pytest.approx(
        AMDParams().piston_area * frame[plant.channels.index('delta_p')])


def test_a_rig_knows_the_soil_channels_without_simulating_the_box():
    """The hardware bridge and the FRF analyzer name a laminar box's frame from its soil.*
    alone: the simulator's own names, whatever the rig's fs and sub-steps (a rig integrates
    nothing; 8 sub-steps would be refused by the simulator)."""
    config = {'plant': 'laminar_box', 'fidelity': 'linear', 'fs': FS, 'servovalve': True,
              'seed': 0}
    soil = {'soil': {'depth': 4.572}}           # 15 ft: 30 layers of 6 in, not the default 31
    simulated = build_plant({**config, 'substeps': 12}, soil).channels
    assert sensor_channels({**config, 'substeps': 8}, soil) == simulated
    assert len(simulated) == len(PLANT_CHANNELS['laminar_box']) + 4 * 30
    assert sensor_channels({**config, 'plant': 'amd_ps'}, {}) == PLANT_CHANNELS['amd_ps']


def test_soil_and_pile_parameters_only_for_the_laminar_box():
    with pytest.raises(ParameterError, match='soil'):
        build_plant({'plant': 'amd_ps', 'fidelity': 'linear', 'fs': FS, 'servovalve': True,
                     'substeps': 8, 'seed': 0}, {'soil': {'k2max': 40.0}})
    with pytest.raises(ParameterError, match="'substeps' = 8"):
        Plant('laminar_box', 'linear', AMDParams(), None, FS, substeps=8,
                     soil=SoilParams(), pile=PileParams())
    with pytest.raises(ParameterError, match='embedment'):
        PileParams(embedment=4.0)


def _short_sfsi_2dof(seconds):
    """config/sfsi_ds_2dof.yaml with `seconds` of shaking (0.5 s fades, 0.5 s post-roll)."""
    data = yaml.safe_load((REPO / 'config' / 'sfsi_ds_2dof.yaml').read_text())
    data['signal_generator']['ros__parameters'].update(
        {'table.duration': seconds, 'table.fade_in': 0.5, 'table.fade_out': 0.5,
         'table.post_roll': 0.5})
    return data


def test_designed_for_the_sampled_loop_with_the_cap_moving_the_ds_force_is_closest():
    """config/sfsi_ds_2dof.yaml shortened to 4 s, in process: the z design for the loop
    plant_sim runs (hydraulics closed at fs) with w, the cap's acceleration, moving between
    samples ('sampled_continuous_w', the scenario's) follows the VS force better than the
    design for the rig's analog loop and than the one for w held (over the full test, gap
    and all: 1.1 % against 5.1 % and 8.2 %; config/sweeps/sfsi_ds_2dof_design.yaml)."""
    data = _short_sfsi_2dof(4.0)
    nrmse = {}
    for loop in ('sampled_continuous_w', 'analog', 'sampled'):
        data['ds_controller']['ros__parameters']['design_loop'] = loop
        result = run_scenario(data)
        assert result.status == 'finished', result.reason
        nrmse[loop] = ds_metrics(result)['force_nrmse']
    assert nrmse['sampled_continuous_w'] < 0.5 * min(nrmse['analog'], nrmse['sampled'])


@pytest.mark.slow
@pytest.mark.process
def test_a_closed_loop_sfsi_test_through_the_node_graph(tmp_path):
    """config/sfsi_ds_2dof.yaml shortened to 2 s of shaking, through scripts/ds_test.sh: the
    bag has one frame per sample with every soil channel, the DS force follows the VS force
    from the measured cap acceleration (NRMSE below 10 %), and the SFSI analysis is written."""
    scenario = tmp_path / 'short_sfsi.yaml'
    scenario.write_text(yaml.safe_dump(_short_sfsi_2dof(2.0)))
    out, run_dir = ds_test(scenario)
    assert out.returncode == 0, out.stdout + out.stderr
    assert check_bag(run_dir / 'bag') == []
    result = read_bag(run_dir / 'bag')
    assert result.status == 'finished' and len(result.frames) == int(3.0 * FS)
    channels = build_plant(
        {'plant': 'laminar_box', 'fidelity': 'linear', 'fs': FS, 'servovalve': True,
         'substeps': 12, 'seed': 0}, {}).channels
    assert tuple(result.channels) == channels
    nrmse = float(out.stdout.split('NRMSE ')[1].split(' %')[0])
    assert 0.0 < nrmse < 10.0
    with open(run_dir / 'sfsi_csr.csv', newline='') as stream:
        rows = list(csv.reader(stream))
    assert len(rows) > SoilParams().layers and 'SFSI analysis' in out.stdout


# -- the numbers of the box: every channel of three SFSI scenarios against a recorded run ----

REFERENCE = REPO / 'test' / 'data' / 'laminar_box_reference.npz'
REFERENCE_STRIDE = 16         # every 16th sample kept (64 Hz): the state carries any change


def _reference_scenarios():
    """Short SFSI scenarios, 3-3.5 s each: the open loop (config/sfsi_superstructure1.yaml:
    3 Hz, 0.1 g under the box, the AMD driven at 0.8 in in phase with the base acceleration,
    the scenario's phase when the reference was recorded), free vibration
    (config/sfsi_free_vibration.yaml: a kick at 0.3 s, 1.5 s of 3 Hz at 0.2 g, a kick at
    2.8 s) and the closed-loop DS (config/sfsi_ds_2dof.yaml); without the pile-soil gap the
    three scenarios have since had (`pile.gap_drag` 1, the default)."""
    short = {'duration': 2.0, 'fade_in': 0.5, 'fade_out': 0.5, 'pre_roll': 0.5,
             'post_roll': 0.5}
    open_loop = yaml.safe_load((REPO / 'config' / 'sfsi_superstructure1.yaml').read_text())
    generator = open_loop['signal_generator']['ros__parameters']
    for signal in ('table', 'reference'):
        generator.update({f'{signal}.{k}': v for k, v in short.items()})
    generator['reference.phase_offset_deg'] = 0.0       # as recorded
    closed = yaml.safe_load((REPO / 'config' / 'sfsi_ds_2dof.yaml').read_text())
    closed['signal_generator']['ros__parameters'].update(
        {f'table.{k}': v for k, v in short.items()})
    free_vibration = short_free_vibration(1.5, 1.0, 1.0, ((0.3, 2.375), (0.0, 0.575)), 3e-4)
    for scenario in (open_loop, free_vibration, closed):  # recorded before the gap
        scenario['plant_sim']['ros__parameters']['pile.gap_drag'] = 1.0
    return {'open_loop': open_loop, 'free_vibration': free_vibration, 'closed_loop_ds': closed}


def _reference_run(scenario):
    result = run_scenario(scenario)
    assert result.status == 'finished', result.reason
    return result


@pytest.mark.parametrize('name', list(_reference_scenarios()))
def test_every_channel_equals_the_recorded_reference(name):
    """Each scenario of `_reference_scenarios` in process: every channel of the sensor frame
    and the program command equal, to 1e-9 of the channel's range, the run recorded at commit
    99e0b10 (test/data/README.md), before the box was compiled (issue 19)."""
    result = _reference_run(_reference_scenarios()[name])
    with np.load(REFERENCE) as data:
        channels, expected = list(data[f'{name}_channels']), data[f'{name}_frames']
        command = data[f'{name}_command']
    assert list(result.channels) == channels
    frames = result.frames[::REFERENCE_STRIDE]
    assert frames.shape == expected.shape
    for values, want, channel in zip(np.column_stack([frames, result.program_command[
            ::REFERENCE_STRIDE]]).T, np.column_stack([expected, command]).T,
                                     channels + ['program_command']):
        span = np.ptp(want)
        assert np.max(np.abs(values - want)) <= 1e-9 * span, channel


def _record_reference():
    """Write `REFERENCE` from this checkout's box (once, at 99e0b10)."""
    arrays = {}
    for name, scenario in _reference_scenarios().items():
        result = _reference_run(scenario)
        arrays[f'{name}_channels'] = np.array(result.channels)
        arrays[f'{name}_frames'] = result.frames[::REFERENCE_STRIDE]
        arrays[f'{name}_command'] = result.program_command[::REFERENCE_STRIDE]
    REFERENCE.parent.mkdir(exist_ok=True)
    np.savez_compressed(REFERENCE, **arrays)


if __name__ == '__main__':
    _record_reference()
