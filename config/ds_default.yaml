# Default DS test (section 4.5.3): AMD on the elastomeric-bearing PS on the shake table, linear
# plant, 1-DOF VS of 5 Hz / 5 % with m = M_t, time-compressed El Centro 1940 NS at 0.9 g.
# A ROS 2 parameters file: run it with scripts/ds_test.sh, or give it to each node with
# --ros-args --params-file. Units SI.
/**:
  ros__parameters:
    fs: 1024.0                  # Hz, every node
plant_sim:
  ros__parameters:
    plant: amd_ps
    fidelity: linear
    clock: lockstep
    ps.horizontal_stiffness: 1.050761e+6   # N/m: 6000 lb/in, the bearings under shaking (3.3.1.1)
hydraulic_controller:
  ros__parameters: {}           # gains: config/testbed.yaml (knobs K_e = 1, K_p = 0)
ds_controller:
  ros__parameters:
    controller: tf
    measured_channel: ps_accel
    vs.type: one_dof
    vs.f_hz: 5.0
    vs.zeta: 0.05               # vs.mass defaults to the proof mass M_t
signal_generator:
  ros__parameters:
    table.type: elcentro
    table.amplitude: 8.826      # m/s^2 = 0.9 g peak
    table.compression: 3.0      # time axis divided by 3 (the paper does not state it)
    table.pre_roll: 0.5         # s
    table.post_roll: 2.0        # s
