# Closed-loop SFSI DS with a virtual 2-DOF superstructure (two stacked stories of M_t / 2 each,
# 2.5 Hz / 5 %, section 4.5's construction) on the pile cap of the laminar box, under the
# 3 Hz, 0.1 g harmonic base motion of the open-loop protocol (config/sfsi_rigid.yaml), so the
# active interface can be set beside the open-loop cases. Run: scripts/ds_test.sh config/sfsi_ds_2dof.yaml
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
    vs.type: two_dof_realistic   # two identical stories of total mass M_t (section 4.4.2)
    vs.f_hz: 2.5
    vs.zeta: 0.05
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
