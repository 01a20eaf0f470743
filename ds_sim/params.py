"""Parameter checking and YAML loading shared by the core models.

Every refusal names the parameter, the value given and what is allowed, so that a lab engineer
reading the message knows what to change before anything moves.
"""
import dataclasses
import math
import sys
from pathlib import Path

import yaml

__all__ = ['ParameterError', 'TestbedSection', 'check_finite', 'check_positive',
           'check_nonnegative', 'check_range', 'load_section', 'from_mapping',
           'default_testbed_file']


class ParameterError(ValueError):
    """A parameter value that is refused, with its name, its value and the allowed range."""

    def __init__(self, name, value, allowed):
        self.name, self.value, self.allowed = name, value, allowed
        super().__init__(f"parameter '{name}' = {value!r} is refused: allowed {allowed}")


def check_finite(name, value):
    try:
        ok = math.isfinite(float(value))
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ParameterError(name, value, 'a finite number')
    return float(value)


def check_positive(name, value):
    value = check_finite(name, value)
    if value <= 0.0:
        raise ParameterError(name, value, '> 0')
    return value


def check_nonnegative(name, value):
    value = check_finite(name, value)
    if value < 0.0:
        raise ParameterError(name, value, '>= 0')
    return value


def check_range(name, value, low, high):
    value = check_finite(name, value)
    if not low <= value <= high:
        raise ParameterError(name, value, f'in [{low}, {high}]')
    return value


def default_testbed_file():
    """`config/testbed.yaml` of the source tree, or of the installed share directory (the
    environment's prefix for a pip install, the ament index for a colcon install)."""
    here = Path(__file__).resolve().parent.parent / 'config' / 'testbed.yaml'
    if here.exists():
        return here
    prefix = Path(sys.prefix) / 'share' / 'ds_testbed' / 'config' / 'testbed.yaml'
    if prefix.exists():
        return prefix
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory('ds_testbed')) / 'config' / 'testbed.yaml'
    except Exception as exc:  # noqa: BLE001 - any lookup failure means the file is missing
        raise FileNotFoundError('config/testbed.yaml not found in the source tree or the '
                                'installed ds_testbed share directory') from exc


def from_mapping(cls, mapping, section):
    """Build dataclass `cls` (all fields floats) from a mapping, refusing unknown keys and
    non-numbers by name. Strings such as ``'1e7'`` (a number to YAML 1.2, a string to PyYAML's
    YAML 1.1) are read as numbers."""
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(mapping) - names)
    if unknown:
        raise ParameterError(f'{section}.{unknown[0]}', mapping[unknown[0]],
                             f'one of {sorted(names)}')
    values = {}
    for key, value in mapping.items():
        try:
            values[key] = float(value)
        except (TypeError, ValueError):
            raise ParameterError(f'{section}.{key}', value, 'a number') from None
    return cls(**values)


def load_section(cls, path, section):
    """Load `section` of the YAML file at `path` into dataclass `cls`."""
    with open(path, encoding='utf-8') as stream:
        data = yaml.safe_load(stream) or {}
    if section not in data:
        raise ParameterError(section, None, f"a '{section}:' section in {path}")
    return from_mapping(cls, data[section] or {}, section)


class TestbedSection:
    """Mixin of the frozen parameter dataclasses read from a section of the testbed file."""

    section = None                   # ClassVar: the section of config/testbed.yaml

    @classmethod
    def paper(cls):
        """The testbed of the dissertation (the dataclass defaults)."""
        return cls()

    @classmethod
    def from_yaml(cls, path=None):
        """Load this section of a testbed file (default `config/testbed.yaml`)."""
        return load_section(cls, path or default_testbed_file(), cls.section)

    def replace(self, **changes):
        return dataclasses.replace(self, **changes)
