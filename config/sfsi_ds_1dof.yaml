# Closed-loop SFSI dynamic substructuring (chapter 5's "next logical step", section 5.5): the
# laminar box with the pile group is the physical subsystem; the AMD on the pile cap is driven
# by the feedforward DS controller (chapter 4) so that it applies the base shear of a virtual
# 1-DOF superstructure of 2.5 Hz / 5 % (mass M_t) to the cap, w = the cap acceleration. Base:
# time-compressed El Centro 1940 NS at 0.2 g. Run: scripts/ds_test.sh config/sfsi_ds_1dof.yaml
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
    controller: discrete        # designed in z (docs/design.md): force NRMSE 8-10x lower than 'tf' here
    design_loop: sampled_continuous_w   # the loop closed at fs, w (the cap) moving between samples
    measured_channel: cap_accel
    vs.type: one_dof
    vs.f_hz: 2.5
    vs.zeta: 0.05
signal_generator:
  ros__parameters:
    table.type: elcentro
    table.amplitude: 1.96133    # m/s^2 = 0.2 g peak
    table.compression: 3.0
    table.pre_roll: 0.5
    table.post_roll: 2.0
