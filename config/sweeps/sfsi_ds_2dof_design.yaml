# The closed-loop SFSI DS of config/sfsi_ds_2dof.yaml (the 2-DOF superstructure on the cap
# under the 3 Hz, 0.1 g harmonic) with each design of the DS controller: in z
# ('discrete') for the rig's analog loop, for plant_sim's loop with w held ('sampled') and with
# w moving between samples ('sampled_continuous_w', the scenario's), and the paper's route
# ('tf', the continuous design discretised; it has no design_loop); each with the scenario's
# pile-soil gap (C_d 0.3) and without it (1). force_nrmse_pct is ds-report's
# (report.ds_metrics). In process, about 40 s on one core:
#   ds-sweep config/sweeps/sfsi_ds_2dof_design.yaml --out docs/sfsi/design_2dof
scenario: ../sfsi_ds_2dof.yaml
cases:
  - {plant_sim.pile.gap_drag: 0.3, ds_controller.controller: discrete,
     ds_controller.design_loop: analog}
  - {plant_sim.pile.gap_drag: 0.3, ds_controller.controller: discrete,
     ds_controller.design_loop: sampled}
  - {plant_sim.pile.gap_drag: 0.3, ds_controller.controller: discrete,
     ds_controller.design_loop: sampled_continuous_w}
  - {plant_sim.pile.gap_drag: 0.3, ds_controller.controller: tf}
  - {plant_sim.pile.gap_drag: 1.0, ds_controller.controller: discrete,
     ds_controller.design_loop: analog}
  - {plant_sim.pile.gap_drag: 1.0, ds_controller.controller: discrete,
     ds_controller.design_loop: sampled}
  - {plant_sim.pile.gap_drag: 1.0, ds_controller.controller: discrete,
     ds_controller.design_loop: sampled_continuous_w}
  - {plant_sim.pile.gap_drag: 1.0, ds_controller.controller: tf}
