# PS characterisation (sections 3.5.3 and 3.3.3.1, Fig. 3.42): the proof mass locked to the PS
# (eq. 3.17-3.19), the shake table driven by a multisine of 0.5 g, 100 Hz band (400 lines of
# 0.25 Hz), 4096-sample periods; the controller off. Gives a_g -> PS and proof-mass
# acceleration, from which `ds-identify` fits K_H, C_H and the vertical bearing sums
# (docs/identification.md). Six periods: the first two are discarded, the 3.9 Hz / 5 % PS
# mode needs about 1 s per e-fold of its transient. For the AMD resting on the PS with the
# hydraulics on (section 3.5.4, Fig. 3.52) set plant_sim.plant: amd_ps.
/**:
  ros__parameters:
    fs: 1024.0
plant_sim:
  ros__parameters:
    plant: amd_ps_locked
    fidelity: linear
ds_controller:
  ros__parameters:
    controller: none
    measured_channel: table_accel
signal_generator:
  ros__parameters:
    table.type: multisine
    table.amplitude: 4.903325       # m/s^2 = 0.5 g
    table.amplitude_convention: peak  # the paper's "0.5 g" read as the peak
    # (rms or per line: docs/reproduction_notes.md, family 2)
    table.period_samples: 4096
    table.f_max: 100.0              # Hz
    table.periods: 6
    table.fade_in: 0.25
    table.pre_roll: 0.5
    table.post_roll: 0.5
