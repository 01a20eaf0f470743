# DS with the PS under a shake-table multisine (section 4.5.2, Fig. 4.19): 1-DOF VS of 5 Hz,
# 5 %, m = M_t on the elastomeric-bearing PS; 0.5 g peak over 1-100 Hz; the PS acceleration
# response to a_g is compared with the imitated system (eq. 4.25).
/**:
  ros__parameters:
    fs: 1024.0
plant_sim:
  ros__parameters:
    plant: amd_ps
    fidelity: linear
    ps.horizontal_stiffness: 1.050761e+6   # N/m: 6000 lb/in under shaking (3.3.1.1)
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
    table.amplitude: 4.903      # m/s^2 = 0.5 g peak
    table.amplitude_convention: peak  # the paper's "0.5 g" read as the peak
    # (rms or per line: docs/reproduction_notes.md, family 2)
    table.period_samples: 4096
    table.f_min: 1.0
    table.f_max: 100.0
    table.periods: 5
    table.fade_in: 0.5
    table.pre_roll: 0.5
    table.post_roll: 1.0
