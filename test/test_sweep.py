"""Parametric sweeps with the in-process runner."""
import math
from pathlib import Path

import pytest

from ds_sim.params import ParameterError
from ds_testbed.sweep import load_sweep, main, run_sweep

CONFIG = Path(__file__).resolve().parent.parent / 'config'


def _sweep(tmp_path, body):
    path = tmp_path / 'sweep.yaml'
    path.write_text(f'scenario: {CONFIG / "amd_only_1dof.yaml"}\n' + body)
    return path


@pytest.fixture(scope='module')
def two_cases(tmp_path_factory):
    """VS 5 and 20 Hz (2 multisine periods) and a refused case, swept in process over 2
    workers: (sweep file, its keys, the rows)."""
    path = _sweep(tmp_path_factory.mktemp('sweep'),
                  'grid:\n  ds_controller.vs.f_hz: [5.0, 20.0]\n'
                  '  signal_generator.table.periods: [2]\n'
                  'cases:\n  - {ds_controller.vs.f_hz: -1.0}\n')
    base, cases, keys = load_sweep(path)
    assert len(cases) == 3
    return path, keys, run_sweep(base, cases, workers=2, progress=False)


@pytest.mark.slow
@pytest.mark.process
def test_grid_and_cases_run_and_a_failed_case_is_a_row(two_cases, tmp_path):
    path, keys, rows = two_cases
    assert keys == ['ds_controller.vs.f_hz', 'signal_generator.table.periods']
    assert [r['status'] for r in rows[:2]] == ['finished', 'finished']
    assert rows[2]['status'].startswith('failed') and 'f_hz' in rows[2]['status']
    # the 5 Hz VS is imitated better than the 20 Hz one in the sampled loop (docs/design.md)
    assert rows[0]['frf_complex_error'] < rows[1]['frf_complex_error'] < 0.1
    assert main([str(path), '--out', str(tmp_path / 'out'), '--workers', '1']) == 0
    text = (tmp_path / 'out' / 'results.csv').read_text()
    assert text.count('\n') == 4
    # the CSV in the units of its header, as every printout: the errors in %
    header, first = [line.split(',') for line in text.splitlines()[:2]]
    for column, name in (('frf_complex_error_pct', 'frf_complex_error'),
                         ('force_nrmse_pct', 'force_nrmse')):
        assert float(first[header.index(column)]) == pytest.approx(100 * rows[0][name],
                                                                   rel=1e-5)
    assert (tmp_path / 'out' / 'summary.png').is_file()


@pytest.mark.parametrize('body,name', [('grid:\n  fs: [1.0]\n', 'sweep.fs'),
                                       ('grid:\n  plant_sim.fidelity: []\n', 'grid'),
                                       ('grids: {}\n', 'sweep.grids'),
                                       ('', 'sweep.grid')])
def test_bad_sweep_files_are_refused_by_name(tmp_path, body, name):
    with pytest.raises(ParameterError, match=name):
        load_sweep(_sweep(tmp_path, body))


@pytest.mark.slow
@pytest.mark.process
def test_a_sweep_through_the_graph_gives_the_rows_of_the_in_process_sweep(two_cases):
    """Two cases (VS 5 and 20 Hz, 2 multisine periods) and a refused one, in process and with
    graph=True (each case ds-graph in a subprocess on its own ROS domain). The graph reproduces
    the runner to 1e-12 of each channel's scale (test_graph); the metrics are smooth functions
    of the samples, so the rows agree to 1e-9 relative, far below the 6 digits of
    results.csv."""
    path, _, ref = two_cases
    base, cases, _ = load_sweep(path)
    got = run_sweep(base, cases, workers=1, progress=False, graph=True)
    assert [r['status'] for r in got[:2]] == ['finished', 'finished']
    assert got[2]['status'] == ref[2]['status'] and 'f_hz' in got[2]['status']
    for a, b in zip(ref, got):
        assert a.keys() == b.keys()
        for key, value in a.items():
            if isinstance(value, float):
                assert b[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key
            else:
                assert b[key] == value, key


def test_too_many_graph_workers_are_refused_by_name(tmp_path):
    base, cases, _ = load_sweep(_sweep(tmp_path, 'grid:\n  ds_controller.vs.f_hz: [5.0]\n'))
    with pytest.raises(ParameterError, match="'workers' = 19"):
        run_sweep(base, cases, workers=19, progress=False, graph=True)
    assert main([str(tmp_path / 'sweep.yaml'), '--workers', '0']) == 2


@pytest.mark.parametrize('key,unit', [('ds_controller.vs.f_hz', 'Hz'),
                                      ('ds_controller.fast_pole_hz', 'Hz'),
                                      ('signal_generator.table.amplitude', 'm/s^2'),
                                      ('signal_generator.reference.amplitude', 'm'),
                                      ('signal_generator.reference.phase_offset_deg', 'deg'),
                                      ('/**.hydraulic.kp_knob', '-'),
                                      ('ds_controller.vs.mass', 'kg'),
                                      ('plant_sim.seed', None)])
def test_the_summary_axis_names_the_swept_key_in_its_unit(key, unit):
    """The sweep's summary.png labels its x axis '<key> [<unit>]'; a key of unknown unit gets
    no unit rather than a guessed one."""
    from ds_testbed.scenario import parameter_unit
    assert parameter_unit(key) == unit


def test_a_laminar_box_case_has_the_numbers_chapter_5_compares(tmp_path):
    """The open-loop SFSI sweep's base shortened to 1 s of 3 Hz: the row carries the
    `sfsi.open_loop_metrics` of its run, and results.csv the accelerations in g."""
    from ds_sim.units import G
    from ds_testbed.runner import run_scenario
    from ds_testbed.sfsi import open_loop_metrics, sfsi_run
    from ds_testbed.sweep import _scenario_with, _write, run_case
    short = {f'signal_generator.{s}.{k}': v for s in ('table', 'reference') for k, v in
             (('duration', 1.0), ('fade_in', 0.25), ('fade_out', 0.25), ('pre_roll', 0.25),
              ('post_roll', 0.25))}
    base, _, _ = load_sweep(CONFIG / 'sweeps' / 'sfsi_phase.yaml')
    case = {**short, 'signal_generator.reference.phase_offset_deg': 90.0}
    row = run_case(base, case)
    assert row['status'] == 'finished'
    expected = open_loop_metrics(sfsi_run(run_scenario(_scenario_with(base, case)), 'case'))
    assert {k: row[k] for k in expected} == expected
    assert math.isfinite(row['stroke_phase_deg'])      # a harmonic base: the phase is read
    _write([row], [], tmp_path)
    header, values = [line.split(',') for line in
                      (tmp_path / 'results.csv').read_text().splitlines()]
    assert float(values[header.index('cap_accel_peak_g')]) == pytest.approx(
        row['cap_accel_peak'] / G, rel=1e-5)
    assert float(values[header.index('stroke_phase_deg')]) == pytest.approx(
        row['stroke_phase_deg'], rel=1e-5)
