# SFSI open-loop protocol (section 5.3.3), case (c): superstructure 2. The laminar box shaken
# at its base by a 3 Hz, 0.1 g harmonic as config/sfsi_rigid.yaml, and the AMD on the pile cap
# driven open loop at the same frequency with an amplitude and a phase offset that stand for
# a superstructure above 3 Hz: the AMD stroke in antiphase with the base acceleration (a 1-DOF
# structure below resonance moves against the load), 0.8 in at 3 Hz, the equivalent of about
# 3.5 Hz with the proof mass (docs/sfsi.md)
/**:
  ros__parameters:
    fs: 1024.0
plant_sim:
  ros__parameters:
    plant: laminar_box
    fidelity: linear
    substeps: 12
hydraulic_controller:
  ros__parameters: {}
ds_controller:
  ros__parameters:
    controller: none
    measured_channel: cap_accel
    use_reference: true         # the reference below is the program command
signal_generator:
  ros__parameters:
    table.type: harmonic
    table.frequency: 3.0
    table.amplitude: 0.980665   # m/s^2 = 0.1 g
    table.duration: 10.0
    table.fade_in: 1.0
    table.fade_out: 1.0
    table.pre_roll: 0.5
    table.post_roll: 2.0
    reference.type: harmonic    # sample-aligned with the base harmonic
    reference.frequency: 3.0
    reference.amplitude: 0.02032          # m = 0.8 in (section 5.4)
    reference.phase_offset_deg: 180.0
    reference.duration: 10.0
    reference.fade_in: 1.0
    reference.fade_out: 1.0
    reference.pre_roll: 0.5
    reference.post_roll: 2.0
