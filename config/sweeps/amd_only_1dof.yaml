# Section 4.4.1 in simulation: the AMD alone imitating 1-DOF VS of 5-40 Hz (5 %, m = M_t) with
# the knob settings (K_e, K_p) = (1, 0) and (1, 9): the paper's 16 experiments of Figs. 4.7-4.9.
# At the paper's 0.5 g (as this multisine's peak) the VS of 25 Hz and up would need more than
# the actuator's 24.5 kN (25.2 kN at 25 Hz, 28.7 kN at 40 Hz; docs/reproduction_notes.md), so
# the table multisine is 0.2 g peak here.
#   ds-sweep config/sweeps/amd_only_1dof.yaml --out runs/sweep_amd_only
scenario: ../amd_only_1dof.yaml
grid:
  ds_controller.vs.f_hz: [5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0]
  /**.hydraulic.kp_knob: [0, 9]
  signal_generator.table.amplitude: [1.961]      # m/s^2 = 0.2 g
