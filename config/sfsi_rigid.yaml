# SFSI open-loop protocol (section 5.3.3), case (a): rigid superstructure. The laminar box
# (saturated sand, six-pile group, AMD on the pile cap; docs/sfsi.md) shaken at its base by a
# 3 Hz, 0.1 g harmonic; the AMD gets no command (held at mid-stroke by the MTS loop), so the
# cap carries the AMD as a rigid mass. Run: scripts/ds_test.sh config/sfsi_rigid.yaml
/**:
  ros__parameters:
    fs: 1024.0
plant_sim:
  ros__parameters:
    plant: laminar_box
    fidelity: linear            # the AMD; soil and p-y springs are always nonlinear
    substeps: 12                # the pile's bending modes need >= 12 at 1024 Hz
    pile.gap_drag: 0.3          # a pile-soil gap, 30 % drag in it (docs/sfsi.md)
hydraulic_controller:
  ros__parameters: {}
ds_controller:
  ros__parameters:
    controller: none
    measured_channel: cap_accel
signal_generator:
  ros__parameters:
    table.type: harmonic
    table.frequency: 3.0        # Hz
    table.amplitude: 0.980665   # m/s^2 = 0.1 g (Figs. 5.9 and 5.10)
    table.duration: 10.0        # s
    table.fade_in: 1.0
    table.fade_out: 1.0
    table.pre_roll: 0.5
    table.post_roll: 2.0
