"""The simulated link's delay (`ds_testbed.frame.CommandDelay`, plant_sim.io_latency): which
program command drives each frame, without ROS."""
from ds_testbed.frame import CommandDelay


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
