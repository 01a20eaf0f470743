# Real-time rehearsal (DESIGN.md section 3, the dress rehearsal for the hardware bridge): the
# default DS test (AMD on the PS, 1-DOF VS 5 Hz / 5 %) with plant_sim ticking at 1024 Hz on the
# wall clock; late valve commands are held and counted, loop latency goes to /diagnostics.
# Shake-table multisine 0.3 g, 1-30 Hz, 60 s.
/**:
  ros__parameters:
    fs: 1024.0
    clock: wall                 # every node: plant ticks on the wall clock, others tolerate skips
plant_sim:
  ros__parameters:
    plant: amd_ps
    fidelity: linear
    ps.horizontal_stiffness: 1.050761e+6
ds_controller:
  ros__parameters:
    controller: tf
    measured_channel: ps_accel
    vs.type: one_dof
    vs.f_hz: 5.0
    vs.zeta: 0.05
signal_generator:
  ros__parameters:
    table.type: multisine
    table.amplitude: 2.942      # m/s^2 = 0.3 g peak
    table.period_samples: 4096
    table.f_min: 1.0
    table.f_max: 30.0
    table.periods: 15           # 60 s
    table.fade_in: 0.5
    table.pre_roll: 0.5
    table.post_roll: 0.5
