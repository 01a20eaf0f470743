# SFSI free-vibration series (section 5.3.3, Fig. 5.10b): the system frequency tracked as the
# soil degrades. One test, so the soil keeps its pore pressure between shakings (the model has
# no drainage): before each 3 Hz shaking (0.05, 0.1, 0.15, 0.2 g, 5 s each) and after the
# last, the base rests 4 s; 1.5 s into the rest, when the shaking's own ring has died out, the
# AMD kicks the pile cap with one 8 Hz cycle of 0.3 mm, small enough for the ring-down to give
# the small-strain frequency and damping. Rigid superstructure otherwise (no AMD command
# between the kicks). The p-y springs leave a gap where the soil yields (pile.gap_drag,
# docs/sfsi.md). Run: scripts/ds_test.sh config/sfsi_free_vibration.yaml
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
    use_reference: true         # the kicks below are the program command
signal_generator:
  ros__parameters:
    table.type: sequence        # each segment 9 s: 4 s quiet, then 5 s of shaking
    reference.type: sequence    # each segment 9 s: a kick 1.5 s into the quiet window
    table.segment1.type: harmonic
    table.segment1.frequency: 3.0
    table.segment1.amplitude: 0.490333   # m/s^2 = 0.05 g
    table.segment1.duration: 5.0
    table.segment1.fade_in: 0.5
    table.segment1.fade_out: 0.5
    table.segment1.pre_roll: 4.0
    table.segment2.type: harmonic
    table.segment2.frequency: 3.0
    table.segment2.amplitude: 0.980665   # m/s^2 = 0.1 g
    table.segment2.duration: 5.0
    table.segment2.fade_in: 0.5
    table.segment2.fade_out: 0.5
    table.segment2.pre_roll: 4.0
    table.segment3.type: harmonic
    table.segment3.frequency: 3.0
    table.segment3.amplitude: 1.470997   # m/s^2 = 0.15 g
    table.segment3.duration: 5.0
    table.segment3.fade_in: 0.5
    table.segment3.fade_out: 0.5
    table.segment3.pre_roll: 4.0
    table.segment4.type: harmonic
    table.segment4.frequency: 3.0
    table.segment4.amplitude: 1.96133   # m/s^2 = 0.2 g
    table.segment4.duration: 5.0
    table.segment4.fade_in: 0.5
    table.segment4.fade_out: 0.5
    table.segment4.pre_roll: 4.0
    table.segment4.post_roll: 4.0      # the last quiet window
    reference.segment1.type: sine
    reference.segment1.frequency: 8.0
    reference.segment1.amplitude: 0.0003   # m
    reference.segment1.cycles: 1
    reference.segment1.pre_roll: 1.5
    reference.segment1.post_roll: 7.375
    reference.segment2.type: sine
    reference.segment2.frequency: 8.0
    reference.segment2.amplitude: 0.0003
    reference.segment2.cycles: 1
    reference.segment2.pre_roll: 1.5
    reference.segment2.post_roll: 7.375
    reference.segment3.type: sine
    reference.segment3.frequency: 8.0
    reference.segment3.amplitude: 0.0003
    reference.segment3.cycles: 1
    reference.segment3.pre_roll: 1.5
    reference.segment3.post_roll: 7.375
    reference.segment4.type: sine
    reference.segment4.frequency: 8.0
    reference.segment4.amplitude: 0.0003
    reference.segment4.cycles: 1
    reference.segment4.pre_roll: 1.5
    reference.segment4.post_roll: 7.375
    reference.segment5.type: sine
    reference.segment5.frequency: 8.0
    reference.segment5.amplitude: 0.0003
    reference.segment5.cycles: 1
    reference.segment5.pre_roll: 1.5
    reference.segment5.post_roll: 2.375
