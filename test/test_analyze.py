"""ds_testbed.analyze: the cases a test is judged by, and the channels and targets chosen."""
from pathlib import Path

import pytest
import yaml

from ds_sim.params import ParameterError
from ds_testbed.analyze import frf_cases
from ds_testbed.runner import run_scenario

CONFIG = Path(__file__).resolve().parent.parent / 'config'


def _run(tmp_path, base, **sections):
    data = yaml.safe_load((CONFIG / base).read_text())
    for node, params in sections.items():
        data[node]['ros__parameters'] = {**(data[node]['ros__parameters'] or {}), **params}
    path = tmp_path / 's.yaml'
    path.write_text(yaml.safe_dump(data))
    return run_scenario(path)


@pytest.fixture(scope='module')
def ds_multisine(tmp_path_factory):
    return _run(tmp_path_factory.mktemp('ms'), 'ds_multisine.yaml',
                signal_generator={'table.periods': 2})


def test_default_target_of_a_ds_test_is_the_imitated_system(ds_multisine):
    (case,) = frf_cases(ds_multisine)
    assert case[0] == 'a_g -> PS acceleration (DS vs imitated system, eq. 4.25)'


def test_vs_target_on_the_ps_compares_the_measured_w_with_the_amd_force(ds_multisine):
    """target 'vs' with the PS: w is the DS controller's measured channel (ps_accel), the output
    the AMD force, -load_cell."""
    (case,) = frf_cases(ds_multisine, target='vs')
    assert case[0] == 'ps_accel -> amd_force (AMD + controller vs H_Fw^VS)'
    assert (case[1] == ds_multisine.channel('ps_accel')).all()
    assert (case[2] == -ds_multisine.channel('load_cell')).all()


@pytest.mark.parametrize('kw,name', [({'target': 'eq_3_14'}, 'target'),
                                     ({'input_channel': 'tilt'}, 'input_channel'),
                                     ({'target': 'vs', 'output_channel': 'load_cel'},
                                      'output_channel')])
def test_targets_and_channels_that_do_not_fit_are_refused_by_name(ds_multisine, kw, name):
    with pytest.raises(ParameterError, match=f"'{name}'"):
        frf_cases(ds_multisine, **kw)


def test_a_channel_the_plant_lacks_is_refused_by_name(tmp_path):
    result = _run(tmp_path, 'amd_only_1dof.yaml', signal_generator={'table.periods': 2})
    with pytest.raises(ParameterError, match="'input_channel' = 'ps_accel'"):
        frf_cases(result, input_channel='ps_accel')
