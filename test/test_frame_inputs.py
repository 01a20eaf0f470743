"""Where the controllers find their inputs (`ds_controller.frame_inputs`), without ROS: the
channels of a frame (`FrameInputs`), and the simulated link's delay (`CommandDelay`,
plant_sim.io_latency): which program command drives each frame."""
import numpy as np
import pytest

from ds_controller.ds_block import DSControllerBlock
from ds_controller.frame_inputs import CommandDelay, FrameInputs
from ds_controller.safety import SafetyLimits
from ds_sim.params import ParameterError
from ds_sim.testbed import plant_channels


def test_the_inputs_are_read_from_the_frames_channels_by_name():
    inputs = FrameInputs(('amd_accel', 'delta_p', 'ps_accel', 'lvdt'), 'ps_accel', 2e-3)
    frame = np.array([1.0, 3e6, -2.0, 0.004])
    assert inputs.ds(frame, 0.25) == (-2.0, 0.25, 0.004, 6000.0)
    assert inputs.interlock(frame) == (0.004, 6000.0)
    assert inputs.hydraulic(frame) == (0.004, 3e6)


def test_a_plant_without_lvdt_or_delta_p_gives_zero_for_them():
    inputs = FrameInputs(('table_accel', 'cap_accel'), 'cap_accel', 2e-3)
    assert inputs.ds([0.5, -1.5]) == (-1.5, 0.0, 0.0, 0.0)
    assert inputs.hydraulic([0.5, -1.5]) == (0.0, 0.0)


def test_a_measured_channel_the_plant_has_not_is_refused_by_name():
    with pytest.raises(ParameterError, match=r"measured_channel.*'cap_accel'.*a channel of "
                       r"this plant: \['lvdt'"):
        FrameInputs(['lvdt', 'delta_p'], 'cap_accel')


def test_the_ds_block_fed_through_the_inputs_of_a_real_plants_frame():
    """On the AMD-on-PS plant's own channel list: the block fed through FrameInputs commands
    what it commands when fed w, LVDT and A_p dP picked out of the frame by hand."""
    channels = list(plant_channels('amd_ps'))
    area = 2.3e-3
    inputs = FrameInputs(channels, 'ps_accel', area)
    limits = SafetyLimits(stroke=1.0, rate=1e3, force=1e9)
    by_inputs, by_hand = (DSControllerBlock(None, limits, 1024.0) for _ in range(2))
    for frame in np.random.default_rng(0).normal(0.0, 1e-3, (50, len(channels))):
        hand = (frame[channels.index('ps_accel')], frame[0], frame[channels.index('lvdt')],
                area * frame[channels.index('delta_p')])
        assert by_inputs.step(*inputs.ds(frame, frame[0])) == by_hand.step(*hand) != 0.0


def test_frame_k_gets_the_command_of_frame_k_minus_d_and_zero_before():
    delay = CommandDelay(2)
    assert [delay.for_frame(k) for k in (0, 1)] == [0.0, 0.0]
    assert delay.for_frame(2) is None                # lockstep: frame 2 waits for command 0
    delay.add(0, 0.5)
    delay.add(1, 0.25)
    assert delay.for_frame(2) == 0.5 and delay.for_frame(3) == 0.25
    assert delay.held == 0


def test_no_latency_is_the_synchronous_loop():
    delay = CommandDelay(0, hold=True)               # nothing to hold: the frame waits
    assert delay.for_frame(0) is None
    delay.add(0, 1.5)
    assert delay.for_frame(0) == 1.5 and delay.held == 0


def test_on_the_wall_clock_a_late_command_is_held_and_counted():
    delay = CommandDelay(1, hold=True)
    delay.add(0, 0.5)
    assert delay.for_frame(1) == 0.5
    assert delay.for_frame(2) == 0.5 and delay.held == 1    # command 1 is late: 0.5 held
    delay.add(1, 0.7)                                # too late for frame 2: it is forgotten
    delay.add(2, 0.9)
    assert delay.for_frame(3) == 0.9 and delay.held == 1
    assert delay.for_frame(5) == 0.9 and delay.held == 2    # frame 4 skipped, command 4 late
