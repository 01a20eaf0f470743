# The closed-loop SFSI DS of config/sfsi_ds_1dof.yaml (the 1-DOF superstructure on the cap
# under El Centro at 0.2 g) with each design of the DS controller: in z
# ('discrete') for the rig's analog loop, for plant_sim's loop with w held ('sampled') and with
# w moving between samples ('sampled_continuous_w', the scenario's), and the paper's route
# ('tf', the continuous design discretised; it has no design_loop); each with the scenario's
# pile-soil gap (C_d 0.3) and without it (1); and the scenario's design with El Centro at
# 0.4 g, where the gap opens wider than in the rigid case (docs/sfsi.md). force_nrmse_pct is
# ds-report's (report.ds_metrics). In process, about 50 s on one core:
#   ds-sweep config/sweeps/sfsi_ds_1dof_design.yaml --out docs/sfsi/design_1dof
scenario: ../sfsi_ds_1dof.yaml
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
  - {plant_sim.pile.gap_drag: 0.3, signal_generator.table.amplitude: 3.92266}   # 0.4 g
  - {plant_sim.pile.gap_drag: 1.0, signal_generator.table.amplitude: 3.92266}
