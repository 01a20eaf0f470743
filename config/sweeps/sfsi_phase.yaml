# Section 5.3.3's open-loop protocol with the AMD's phase offset varied: the paper drove the AMD
# "with the same frequency but at different amplitudes and phase offsets relative to the
# laminar box excitation" and gives neither phase. Superstructure 1's scenario (0.8 in at 3 Hz)
# at every 30 deg of offset to the base acceleration, and more finely from 305 to 55 deg, where
# the stroke leads the cap's acceleration by 0-180 deg, the phases of a passive structure, or
# comes close to it (docs/sfsi.md, "the phase offset"); each row has the stroke's phase to the
# cap (stroke_phase_deg). 33 cases, about a minute:
#   ds-sweep config/sweeps/sfsi_phase.yaml --out docs/sfsi/phase_offset
scenario: ../sfsi_superstructure1.yaml
grid:
  signal_generator.reference.phase_offset_deg: [0.0, 30.0, 60.0, 90.0, 120.0, 150.0, 180.0,
                                                210.0, 240.0, 270.0, 300.0, 330.0,
                                                328.5, 329.0, 332.0, 334.0, 340.0, 345.0,
                                                350.0, 355.0, 40.0, 45.0, 50.0, 55.0,
                                                305.0, 312.0, 318.0, 322.0, 325.0, 327.0,
                                                336.0, 338.0, 342.0]
