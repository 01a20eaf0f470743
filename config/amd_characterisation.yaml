# AMD characterisation (section 3.5.2, Fig. 3.34): controller off, program command = multisine
# of 4096 samples (4 s), 128 Hz band (512 lines); the AMD on the table at rest. Gives the
# u -> LVDT, u -> dP and u -> acceleration responses of eq. 3.13/3.14. Amplitude 0.1 in, half
# of Fig. 3.34's 0.2 in: with the knobs at (1, 0) the linear model's force would peak near
# 29 kN at 0.2 in, beyond both the 24.5 kN limit and P_S A_p = 28 kN.
# 32 periods (2 min 8 s): with sensor noise the discrete DS design from the fit is within
# 1.2x of the design from the true parameters for a 5-10 Hz VS only from about 32 periods on
# (4 periods: up to 1.5x; 20-40 Hz VS: 4 periods suffice; docs/identification.md, section 4).
# A plant with friction (the nonlinear AMD's 445 N Coulomb force; a real rig): ds-identify then
# fits the hydraulics alone (docs/identification.md, section 4.1), which needs the peak dP at
# most 7 % of P_S - P_R (the valve's flow nonlinearity) and, at that small stroke, 12 periods
# for the LVDT's noise. A 0.1 in test of such a plant is refused with the amplitude to use
# (0.000376 m = 0.015 in for the AMD of docs/identification.md); then repeat it with
# reference.amplitude set to that (at least 12 periods).
/**:
  ros__parameters:
    fs: 1024.0
plant_sim:
  ros__parameters:
    plant: amd_on_table
    fidelity: linear
ds_controller:
  ros__parameters:
    controller: none
    measured_channel: table_accel
    use_reference: true
signal_generator:
  ros__parameters:
    reference.type: multisine
    reference.amplitude: 0.00254    # m = 0.1 in
    reference.period_samples: 4096
    reference.f_max: 128.0          # Hz: 512 lines of 0.25 Hz
    reference.periods: 32
    reference.fade_in: 0.25
    reference.pre_roll: 0.5
    reference.post_roll: 1.0
