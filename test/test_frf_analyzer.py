"""The frf_analyzer node: live estimates as the test runs, the same final numbers as ds-analyze
on the bag, errors of its own that never end the test."""
import csv
from pathlib import Path

import pytest
import yaml

from ds_testbed.analyze import analyze
from ds_testbed.nodes.graph import run_graph
from ds_testbed.bag import read_bag, typestore
from ds_testbed.nodes.ros_common import NodeFailure

CONFIG = Path(__file__).resolve().parent.parent / 'config'


def _scenario(tmp_path, base, **sections):
    data = yaml.safe_load((CONFIG / base).read_text())
    for node, params in sections.items():
        data.setdefault(node, {'ros__parameters': {}})
        data[node]['ros__parameters'] = {**(data[node]['ros__parameters'] or {}), **params}
    path = tmp_path / 's.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


def _analyzer_statuses(bag):
    """(message, {key: value}) of every frf_analyzer status recorded in the bag."""
    from rosbags.rosbag2 import Reader
    out = []
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic == '/diagnostics']
        for _, _, raw in reader.messages(conns):
            msg = typestore().deserialize_cdr(raw, 'diagnostic_msgs/msg/DiagnosticArray')
            out += [(s.message, {kv.key: kv.value for kv in s.values}) for s in msg.status
                    if s.name == 'frf_analyzer']
    return out


def _analyzer(nodes):
    return next(n for n in nodes if type(n).__name__ == 'FRFAnalyzerNode')


@pytest.mark.slow
@pytest.mark.process
@pytest.mark.ros
def test_ds_analyze_on_the_default_scenario_bag_reproduces_the_live_numbers(short_default_runs,
                                                                          tmp_path):
    """Acceptance (issue 4): the default scenario (El Centro, shortened roll) through ds-graph
    with the analyser and a bag, then ds-analyze on the bag. Both estimate with one function
    (`analyze.compare_cases`) on the same frames (float64 through CDR unchanged), so the numbers
    are identical, not merely close: the printed lines are equal as text, the full-precision
    values the analyser published (and the recorder kept) are equal as floats, and the two
    CSV files are equal."""
    bag, live, offline = short_default_runs.bag, short_default_runs.live, tmp_path / 'offline'
    node = _analyzer(short_default_runs.nodes)
    offline.mkdir()
    lines = analyze(bag, offline)
    assert node.lines and node.lines == lines[:len(node.lines)]
    final = [v for m, v in _analyzer_statuses(bag) if m.startswith('final')]
    assert len(final) == 1
    result = read_bag(bag)
    from ds_testbed.analyze import compare_cases, frf_cases
    (offline_c,) = compare_cases(result, frf_cases(result))
    assert final[0]['0.case'] == offline_c.name
    assert float(final[0]['0.complex_error']) == offline_c.error
    assert float(final[0]['0.magnitude_error_max_db']) == offline_c.magnitude.max
    assert float(final[0]['0.phase_error_max_deg']) == offline_c.phase.max
    assert int(final[0]['frames']) == len(result.frames)
    assert (live / 'live_frf.csv').read_text() == (offline / 'frf.csv').read_text()
    assert (live / 'live_frf.png').is_file() and (live / 'live_frf.md').is_file()
    # the time-history metrics of the DS test: both pairs, raw and low-passed; J2 is the
    # NRMSE ds-report prints
    from ds_testbed.report import ds_metrics
    with open(offline / 'time_history.csv', encoding='utf-8') as stream:
        rows = list(csv.DictReader(stream))
    assert [(r['pair'][:5], r['filter']) for r in rows] == [
        ('AMD f', 'raw'), ('AMD f', 'low-pass 25 Hz'), ('PS ac', 'raw'),
        ('PS ac', 'low-pass 25 Hz')]
    m = ds_metrics(result)
    assert float(rows[0]['j2_percent']) == pytest.approx(100 * m['force_nrmse'], rel=1e-7)
    assert float(rows[2]['j2_percent']) == pytest.approx(100 * m['ps_accel_nrmse'], rel=1e-7)
    assert '# Time histories' in (offline / 'analysis.md').read_text()


@pytest.mark.slow
@pytest.mark.ros
def test_multisine_estimate_is_updated_as_periods_complete(tmp_path):
    """AMD alone with a 10 Hz VS, 3 periods of 4096 samples: one live estimate per period after
    the skipped transient one (2), each published with its period count; the final error is
    the one section 4.4's linear loop gives (README: 2.1 %; below 3 %)."""
    path = _scenario(tmp_path, 'amd_only_1dof.yaml', signal_generator={'table.periods': 3})
    bag = tmp_path / 'bag'
    code, nodes = run_graph(path, bag=bag, analyzer=tmp_path / 'live', timeout=300)
    assert code == 0
    progress = [v for m, v in _analyzer_statuses(bag) if 'blocks' in v and 'frames' in v
                and not m.startswith('final')]
    assert [int(v['blocks']) for v in progress] == [1, 2]
    assert [int(v['0.averaged']) for v in progress] == [1, 2]
    assert all(int(v['frames']) % 4096 == int(progress[0]['frames']) % 4096 for v in progress)
    node = _analyzer(nodes)
    assert node.comparisons[0].estimate.n_periods == 2
    assert node.comparisons[0].error < 0.03
    with open(tmp_path / 'live' / 'live_frf.csv', encoding='utf-8') as stream:
        rows = list(csv.DictReader(stream))
    assert len(rows) == len(node.comparisons[0].estimate.freq)


@pytest.mark.slow
@pytest.mark.ros
def test_the_live_analysis_and_ds_analyze_warn_of_a_saturated_valve(tmp_path):
    """A VS of 1.2 M_t saturates the valve (test_prediction): the live analyser's lines and
    ds-analyze's both carry the summary's warning, with the count of saturated samples."""
    path = _scenario(tmp_path, 'ds_default.yaml',
                     ds_controller={'vs.mass': 1.2 * 688.24846252},
                     signal_generator={'table.post_roll': 0.5, 'table.pre_roll': 0.25})
    bag, live = tmp_path / 'bag', tmp_path / 'live'
    code, nodes = run_graph(path, bag=bag, analyzer=live, timeout=300)
    assert code == 0
    valve = read_bag(bag).channel('valve_command')
    saturated = int((abs(valve) >= 10.0 * (1 - 1e-9)).sum())
    assert saturated > 0
    said = f'WARNING: the valve command sat at its saturation (10 V) for {saturated} samples'
    assert any(line.startswith(said) for line in _analyzer(nodes).lines)
    assert said in (live / 'live_frf.md').read_text()
    (tmp_path / 'offline').mkdir()
    assert any(line.startswith(said) for line in analyze(bag, tmp_path / 'offline'))
    assert said in (tmp_path / 'offline' / 'analysis.md').read_text()


@pytest.mark.slow
@pytest.mark.ros
def test_a_target_that_does_not_fit_is_reported_and_the_test_still_finishes(tmp_path):
    """eq. 3.14 asked of a DS test: the analyser says why (naming the parameter), exits 1, and
    the test itself finishes (the master's status in the bag)."""
    path = _scenario(tmp_path, 'amd_only_1dof.yaml', signal_generator={'table.periods': 2},
                     frf_analyzer={'target': 'eq_3_14'})
    bag = tmp_path / 'bag'
    code, nodes = run_graph(path, bag=bag, analyzer=tmp_path / 'live', timeout=300)
    node = _analyzer(nodes)
    assert code == 1 and node.exit_code == 1
    assert "parameter 'target' = 'eq_3_14' is refused" in node.error
    assert read_bag(bag).status == 'finished'
    assert all(n.exit_code == 0 for n in nodes if n is not node)
    assert not (tmp_path / 'live' / 'live_frf.csv').exists()


@pytest.mark.ros
@pytest.mark.parametrize('params,name', [({'target': 'bode'}, 'target'),
                                         ({'output_channel': 'tilt'}, 'output_channel')])
def test_bad_analyzer_parameters_are_refused_at_start_up(tmp_path, params, name):
    path = _scenario(tmp_path, 'amd_only_1dof.yaml', frf_analyzer=params)
    with pytest.raises(NodeFailure, match=name):
        run_graph(path, analyzer=tmp_path / 'live', timeout=60)


def test_frames_are_decoded_in_batches_as_rosbags_reads_them():
    """The analyser's batch decoder (numpy over frames laid out as the first) and its fallback
    (a frame with another layout, decoded alone) give the stamps and values rosbags' own
    deserialiser reads; a change of channels is refused."""
    import numpy as np
    from ds_testbed.nodes.frf_analyzer_node import _Frames
    from helpers import joint_state
    rng = np.random.default_rng(1)
    names = ('lvdt', 'delta_p', 'ps_accel')
    values = rng.normal(size=(6, 3)) * [1e-3, 1e6, 10.0]
    stamps = [k * 976_562 + (k % 2) for k in range(6)]
    frames = _Frames()
    for k in range(3):
        frames.raw.append(joint_state(stamps[k], names, values[k]))
    assert frames.first() == (stamps[0], names)
    got_stamps, got = frames.decoded()                       # the batch path
    assert list(got_stamps) == stamps[:3] and np.array_equal(got, values[:3])
    frames.raw.append(joint_state(stamps[3], names, values[3], frame_id='rig'))  # fallback
    frames.raw += [joint_state(stamps[k], names, values[k]) for k in (4, 5)]
    got_stamps, got = frames.decoded()
    assert list(got_stamps) == stamps and np.array_equal(got, values)
    frames.raw.append(joint_state(stamps[5] + 976_562, names[:2], values[5, :2]))
    with pytest.raises(ValueError, match='channels changed'):
        frames.decoded()
