# Friction test of section 3.5.1 (Fig. 3.33): the AMD alone on the table at rest, controller
# off, the program command a triangle (constant-velocity ramps, zero acceleration on them), so
# that the actuator force on the ramps is the friction. It is read twice: A_p dP (the dP cell)
# and the load cells (the channel load_cell), which do not see the friction inside the
# actuator (the seals): amd.seal_friction. The paper gives the total, "about 100lb"
# (amd.friction_force, config/testbed.yaml), and that the dP cell reads more than the load
# cells; it does not give the split: 50 lb inside here is an assumption, for the comparison.
# The nonlinear plant (the linear one has no friction). Velocity 4 x amplitude x frequency:
# 25.4 mm x 0.5 Hz = 50.8 mm/s (2 in/s); ds-reproduce family 8 runs 1, 2 and 4 in/s.
/**:
  ros__parameters:
    fs: 1024.0
plant_sim:
  ros__parameters:
    plant: amd_on_table
    fidelity: nonlinear
    amd.seal_friction: 222.41       # N = 50 lb of the 100 lb (an assumption, see above)
ds_controller:
  ros__parameters:
    controller: none
    measured_channel: table_accel
    use_reference: true
signal_generator:
  ros__parameters:
    reference.type: triangle
    reference.amplitude: 0.0254     # m = 1 in
    reference.frequency: 0.5        # Hz
    reference.cycles: 4
    reference.pre_roll: 0.5
    reference.post_roll: 0.5
