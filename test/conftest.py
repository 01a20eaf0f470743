"""Shared fixtures. The network rule holds for every test process, with or without ROS."""
import os

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
os.environ.setdefault('MPLBACKEND', 'Agg')

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from ds_sim.amd import AMDParams  # noqa: E402
from ds_sim.amd_ps import PSParams  # noqa: E402
from ds_controller.hydraulic import HydraulicGains  # noqa: E402

LB = 4.4482216152605
INCH = 0.0254
LB_PER_IN = LB / INCH          # N/m per lb/in; also kg per lb*s^2/in
LBS_PER_IN = LB / INCH         # N*s/m per lb*s/in


@pytest.fixture
def amd():
    return AMDParams.paper()


@pytest.fixture
def ps():
    return PSParams.paper()


@pytest.fixture(params=[(1, 0), (1, 9)], ids=['knobs1-0', 'knobs1-9'])
def knob_gains(request):
    return HydraulicGains.from_knobs(*request.param)


def assert_sig(actual, expected, digits=3):
    """Equal to `digits` significant digits: within one unit of the last digit of `expected`."""
    actual, expected = np.atleast_1d(actual).astype(float), np.atleast_1d(expected).astype(float)
    assert actual.shape == expected.shape, (actual, expected)
    for a, e in zip(actual, expected):
        unit = 10.0 ** (np.floor(np.log10(abs(e))) - (digits - 1))
        assert abs(a - e) <= unit, f'{a:.6g} != {e:.6g} to {digits} significant digits'
