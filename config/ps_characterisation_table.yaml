# ps_characterisation.yaml with the shake-table extension rotating (sections 3.5.3-3.5.4,
# Figs. 3.42, 3.46, 3.52; ds_sim.table): the table's multisine drives the extension's rocking
# mode, which gives the PS a rotational base acceleration alpha_g besides a_g (eq. 3.15a), and
# the a_g -> PS and proof-mass accelerations the extra peak the paper measures at about 45 Hz.
# f_e = 45 Hz is fitted to that peak (it lands at 45.0 Hz); the rest of the extension
# (ps.table_* in config/testbed.yaml) is assumed: the paper gives no model of the rotation.
# table_accel is then a_g at the base of the PS (the paper's accelerometer there, Fig. 3.46d).
# A variant, not ps_characterisation.yaml itself: ds-identify fits that test with the model
# without rotation. ds-reproduce family 10 runs both, and plant amd_ps (Fig. 3.52).
/**:
  ros__parameters:
    fs: 1024.0
plant_sim:
  ros__parameters:
    plant: amd_ps_locked
    fidelity: linear
    ps.table_rotation_frequency: 45.0   # Hz (fitted, see above)
ds_controller:
  ros__parameters:
    controller: none
    measured_channel: table_accel
signal_generator:
  ros__parameters:
    table.type: multisine
    table.amplitude: 4.903325       # m/s^2 = 0.5 g
    table.amplitude_convention: peak  # the paper's "0.5 g" read as the peak
    table.period_samples: 4096
    table.f_max: 100.0              # Hz
    table.periods: 6
    table.fade_in: 0.25
    table.pre_roll: 0.5
    table.post_roll: 0.5
