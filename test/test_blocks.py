"""Plant blocks stepped sample by sample against scipy's simulation of the same model."""
import numpy as np
import pytest
import scipy.signal

from ds_sim.amd import amd_open_loop
from ds_sim.amd_ps import amd_ps_open_loop
from ds_sim.blocks import LinearPlant
from ds_sim.params import ParameterError
from ds_controller.hydraulic import PAPER_SECTION_423_GAINS
from ds_sim.amd import amd_linear

FS = 1024.0


@pytest.mark.parametrize('model', ['amd', 'amd_ps'])
def test_linear_plant_equals_lsim_with_zero_order_hold(amd, ps, model):
    sys = amd_open_loop(amd) if model == 'amd' else amd_ps_open_loop(amd, ps)
    n = 2048
    rng = np.random.default_rng(7)
    t = np.arange(n) / FS
    u = np.column_stack([0.5 * np.sin(2 * np.pi * 3 * t) + 0.05 * rng.normal(size=n)]
                        + [2.0 * rng.normal(size=n) for _ in range(sys.ninputs - 1)])
    block = LinearPlant(sys, FS)
    y0 = block.reset()
    y = np.array([y0] + [block.step(uk) for uk in u[:-1]])
    _, ref, _ = scipy.signal.lsim((sys.A, sys.B, sys.C, sys.D), u, t, interp=False)
    scale = np.max(np.abs(ref), axis=0)
    assert np.all(np.max(np.abs(y - ref), axis=0) <= 1e-9 * scale)
    assert block.output_names == tuple(sys.output_labels)


def test_plant_with_feedthrough_is_refused(amd):
    with pytest.raises(ParameterError, match='feedthrough'):
        LinearPlant(amd_linear(amd, PAPER_SECTION_423_GAINS), FS)
