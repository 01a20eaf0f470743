"""MTS 458 gains, knob calibrations (Table 3.7, eq. 3.21) and the controller block."""
import pytest

from ds_controller.hydraulic import (HydraulicController, HydraulicGains, ke_from_knob,
                                     kp_from_knob)
from ds_sim.params import ParameterError

INCH, PSI = 0.0254, 6894.757293168361


def test_table_calibration_reproduces_table_3_7():
    assert ke_from_knob(1) * INCH == pytest.approx(12.24)
    assert ke_from_knob(8) * INCH == pytest.approx(42.06)
    assert kp_from_knob(9) * PSI == pytest.approx(0.00283)
    assert ke_from_knob(2.5) * INCH == pytest.approx((13.73 + 14.99) / 2)


def test_eq_3_21_agrees_with_measured_table_at_high_settings():
    """The circuit formula and the measurement agree within a few percent at K_e knob 8 and
    within 12 % at knob 1 (the paper's Fig. 3.29 shows the same spread)."""
    assert ke_from_knob(8, 'eq3.21') == pytest.approx(ke_from_knob(8), rel=0.01)
    assert ke_from_knob(1, 'eq3.21') == pytest.approx(ke_from_knob(1), rel=0.12)
    # K_p knob 0 is the potentiometer end stop: 100K / 502.3K / 498.8 psi/V
    assert kp_from_knob(0) * PSI == pytest.approx(100 / 502.3 / 498.8, rel=1e-9)
    assert kp_from_knob(0, 'eq3.21') == kp_from_knob(0)


@pytest.mark.parametrize('call,name', [
    (lambda: ke_from_knob(9), 'ke_knob'), (lambda: ke_from_knob(0.5), 'ke_knob'),
    (lambda: kp_from_knob(10), 'kp_knob'), (lambda: kp_from_knob(-1, 'eq3.21'), 'kp_knob'),
    (lambda: ke_from_knob(1, 'guess'), 'calibration'), (lambda: HydraulicGains(-1, 0), "'ke'"),
    (lambda: HydraulicGains(500, -1e-8), "'kp'"),
    (lambda: HydraulicController(HydraulicGains(500, 0), valve_saturation=0), 'valve_saturation'),
])
def test_bad_gains_are_refused_by_name(call, name):
    with pytest.raises(ParameterError, match=name):
        call()


def test_controller_law_and_saturation():
    g = HydraulicGains(ke=500.0, kp=1e-7)
    c = HydraulicController(g, valve_saturation=10.0)
    assert c.step(0.01, 0.002, 2e6) == pytest.approx(500 * 0.008 - 0.2)
    assert c.step(1.0, 0.0, 0.0) == 10.0 and c.step(-1.0, 0.0, 0.0) == -10.0
    assert c.saturated == 2


def test_gains_from_config_mapping():
    assert HydraulicGains.from_config({'ke': 600.0, 'kp': 1e-7}) == HydraulicGains(600.0, 1e-7)
    assert HydraulicGains.from_config({'ke_knob': 1, 'kp_knob': 9}) == \
        HydraulicGains.from_knobs(1, 9)
