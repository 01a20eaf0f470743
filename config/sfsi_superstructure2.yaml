# SFSI open-loop protocol (section 5.3.3), case (c): superstructure 2. The laminar box shaken
# at its base by a 3 Hz, 0.1 g harmonic as config/sfsi_rigid.yaml, and the AMD on the pile cap
# driven open loop at the same frequency with an amplitude and a phase offset that stand for
# a superstructure above 3 Hz: 0.8 in commanded (section 5.4; about 18.3 mm achieved, the
# relative displacement of a 5 % structure of about 3.3 Hz at the rigid case's 3 Hz cap
# acceleration, 0.143 g without the gap: the estimate by amplitude; by phase 3.4 Hz, below),
# at a phase offset to the base acceleration of 27 deg, where the stroke leads the cap's own
# steady 3 Hz acceleration by 158 deg, the phase of a 3.4 Hz, 5 % structure's
# relative displacement (`stroke_phase_deg`, config/sweeps/sfsi_phase.yaml: the cap lags the
# base by about 100 deg, so an offset to the base of 180 is not a structure above 3 Hz;
# docs/sfsi.md). Those phases were measured without the pile-soil gap; with the gap below
# the stroke leads the cap by 168 deg, a 5 % structure of about 3.8 Hz (at this stroke no
# offset leads by less than about 140 deg, 139.6 at 340)
/**:
  ros__parameters:
    fs: 1024.0
plant_sim:
  ros__parameters:
    plant: laminar_box
    fidelity: linear
    substeps: 12
    pile.gap_drag: 0.3          # a pile-soil gap, 30 % drag in it (docs/sfsi.md)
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
    reference.phase_offset_deg: 27.0
    reference.duration: 10.0
    reference.fade_in: 1.0
    reference.fade_out: 1.0
    reference.pre_roll: 0.5
    reference.post_roll: 2.0
