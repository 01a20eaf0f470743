"""The testbed file (``testbed_file``, default the package's config/testbed.yaml) and the
hydraulic controller built from its ``hydraulic:`` section.

Light on purpose: the hydraulic controller node needs nothing else of `ds_testbed.build` (which
imports the plant models and python-control, seconds of start-up).
"""
import functools
from pathlib import Path

import yaml

from ds_controller.hydraulic import HydraulicController, HydraulicGains
from ds_sim.params import ParameterError, default_testbed_file

__all__ = ['testbed_section', 'hydraulic_gains', 'build_hydraulic']


def testbed_section(params, section):
    """One section of the testbed file (``testbed_file``, or the package's), as a dict."""
    path = Path(params.get('testbed_file') or default_testbed_file())
    try:
        data = _read_yaml(path, path.stat().st_mtime_ns)
    except (OSError, yaml.YAMLError) as exc:
        reason = getattr(exc, 'strerror', None) or str(exc).splitlines()[0]
        raise ParameterError('testbed_file', str(path),
                             f'a readable testbed YAML file ({reason})') from None
    if not isinstance(data, dict):
        raise ParameterError('testbed_file', str(path), 'a YAML file of sections (amd:, ps:, ...)')
    return dict(data.get(section) or {})


@functools.lru_cache(maxsize=8)
def _read_yaml(path, mtime_ns):
    with open(path, encoding='utf-8') as stream:
        return yaml.safe_load(stream) or {}


def hydraulic_gains(params, groups):
    """Gains from the testbed file's ``hydraulic:`` section with the scenario's overrides.

    Gains given in engineering units in the scenario replace the file's knob settings (and
    vice versa). K_d must be 0: the testbed has no velocity sensor, so neither the hydraulic
    controller nor the in-process runner can apply it, and a design model with it would not be
    the loop that runs."""
    file_section = testbed_section(params, 'hydraulic')
    scenario = groups.get('hydraulic', {})
    for given, replaced in ((('ke', 'kp'), ('ke_knob', 'kp_knob')),
                            (('ke_knob', 'kp_knob'), ('ke', 'kp'))):
        if any(k in scenario for k in given):
            for k in replaced:
                file_section.pop(k, None)
    mapping = {**file_section, **scenario}
    known = {'ke', 'kp', 'kd', 'ke_knob', 'kp_knob', 'calibration'}
    unknown = sorted(set(mapping) - known)
    if unknown:
        raise ParameterError(f'hydraulic.{unknown[0]}', mapping[unknown[0]],
                             f'one of {sorted(known)}')
    gains = HydraulicGains.from_config(mapping)
    if gains.kd != 0.0:
        raise ParameterError('hydraulic.kd', gains.kd, '0 (the testbed has no velocity sensor)')
    return gains


def build_hydraulic(params, groups):
    return HydraulicController(hydraulic_gains(params, groups), params['valve_saturation'])
