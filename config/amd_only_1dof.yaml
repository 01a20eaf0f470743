# AMD alone on the shake table imitating a 1-DOF VS (section 4.4.1, Figs. 4.7-4.9): 10 Hz,
# 5 % VS with m = M_t; shake-table multisine of 0.5 g peak over 1-100 Hz; w = table
# acceleration. The w -> A_p dP frequency response is compared with H_Fw^VS.
/**:
  ros__parameters:
    fs: 1024.0
plant_sim:
  ros__parameters:
    plant: amd_on_table
    fidelity: linear
ds_controller:
  ros__parameters:
    controller: tf
    measured_channel: table_accel
    vs.type: one_dof
    vs.f_hz: 10.0
    vs.zeta: 0.05
signal_generator:
  ros__parameters:
    table.type: multisine
    table.amplitude: 4.903      # m/s^2 = 0.5 g peak
    table.amplitude_convention: peak  # the paper's "0.5 g" read as the peak
    # (rms or per line: docs/reproduction_notes.md, family 2)
    table.period_samples: 4096  # 4 s, 0.25 Hz lines
    table.f_min: 1.0            # Hz
    table.f_max: 100.0          # Hz
    table.periods: 5
    table.fade_in: 0.5          # s
    table.pre_roll: 0.5
    table.post_roll: 1.0
