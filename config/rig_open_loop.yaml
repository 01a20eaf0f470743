# Rig commissioning / link test: the AMD on the PS driven open loop (controller off) by a
# 3 Hz, 5 mm program-command sine while the table shakes a 3 Hz, 1 m/s^2 sine, 4 s each.
# The first test to run on a new rig link (scripts/ds_test.sh --plant rig), and the scenario
# of the fault-injection tests: no feedback through the link, so late commands only hold
# the command (nothing can go unstable), and every command is known in advance. The commands
# go over the link (controller_location: graph), so the command path is what it tests.
/**:
  ros__parameters:
    fs: 1024.0
    clock: wall
plant_sim:
  ros__parameters:
    plant: amd_ps
    fidelity: linear
    ps.horizontal_stiffness: 1.050761e+6
hydraulic_controller:
  ros__parameters: {}           # knobs K_e = 1, K_p = 0 (config/testbed.yaml)
ds_controller:
  ros__parameters:
    controller: none
    use_reference: true
signal_generator:
  ros__parameters:
    table.type: sine
    table.frequency: 3.0
    table.amplitude: 1.0        # m/s^2
    table.duration: 4.0
    table.fade_in: 0.5
    table.pre_roll: 0.25
    table.post_roll: 0.25
    reference.type: sine
    reference.frequency: 3.0
    reference.amplitude: 0.005  # m
    reference.duration: 4.0
    reference.fade_in: 0.5
    reference.pre_roll: 0.25
    reference.post_roll: 0.25
hardware_bridge:
  ros__parameters:
    controller_location: graph
