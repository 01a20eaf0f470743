# The testbed of the dissertation (Tables 3.1-3.7), in SI units.
# Each value carries the paper's original in a comment. Conversions: 1 in = 0.0254 m,
# 1 lb = 4.4482216152605 N, 1 psi = 6894.757293 Pa, 1 lb*s^2/in = 175.126835 kg.
amd:
  proof_mass: 688.24846252        # kg        M_t = 3.93 lb*s^2/in (1520 lb), to all digits
  piston_area: 1.354836e-3        # m^2       A_p = 2.1 in^2
  mid_stroke: 0.0762              # m         x_m = 3 in (dynamic stroke +-3 in)
  oil_column_frequency: 27.0      # Hz        Table 3.6
  oil_column_damping: 0.14        # -         Table 3.6
  flow_gain: 8.273709e+8           # Pa/s/V    d = 12e+4 psi/s/V (eq. 3.11)
  servovalve_cutoff: 30.0         # Hz        alpha_s = 2*pi*30 rad/s (MTS 252.25, Fig. 3.6)
  valve_saturation: 10.0          # V         servovalve command limit
  supply_pressure: 2.0684272e+7    # Pa        P_S = 3000 psi
  return_pressure: 0.0            # Pa        P_R ~ atmospheric
  friction_force: 444.82          # N         ~100 lb (section 3.5.1)
  seal_friction: 0.0              # N         its part inside the actuator, which the load cells do not see (3.5.1, Fig. 3.33: "larger" from dP than from the load cells; the split is not given); 0: load_cell = A_p dP. config/load_cell_friction.yaml takes 222.41 (50 lb) as an assumption

ps:                               # elastomeric-bearing physical subsystem (Tables 3.4-3.6)
  mass: 1313.451                  # kg        m_PS = 7.50 lb*s^2/in (2890 lb)
  inertia: 205.632                # kg*m^2    I_PS = 1820 lb*s^2*in (eq. 3.20)
  proof_mass_inertia: 117.278     # kg*m^2    I_t = 1038 lb*s^2*in
  horizontal_stiffness: 1.225888e+6    # N/m   K_H = 7000 lb/in (small amplitude; 6000 lb/in = 1.050761e+6 under shaking)
  horizontal_damping: 4010.40     # N*s/m     C_H = 22.9 lb*s/in
  vertical_stiffness_1: 6.304566e+7    # N/m   K_1v = 360 000 lb/in
  vertical_stiffness_2: 6.654820e+7    # N/m   K_2v = 380 000 lb/in
  vertical_damping_1: 14202.79    # N*s/m     C_1v = 81.1 lb*s/in
  vertical_damping_2: 14605.58    # N*s/m     C_2v = 83.4 lb*s/in
  bearing_spacing: 0.9144         # m         L = 36 in
  proof_mass_height: 0.4064       # m         h = 16 in
  h1: 0.06985                     # m         h_1 = 2.75 in
  h2: 0.142875                    # m         h_2 = 5.625 in
  h3: 0.3683                      # m         h_3 = 14.5 in
  eccentricity: 0.0               # m         e (Fig. 3.20; not tabulated, taken as 0)
  bearing_reference_displacement: 0.0  # m      x_r of the hysteretic bearings (hyperbolic Masing, initial stiffness K_H); 0: linear. Fitted: 0.033 m (1.3 in) with K_H = 7000 lb/in, the x_r at which the 0.5 g table multisine (Figs. 3.42, 3.52) gives the PS peak of K_H = 6000 lb/in ("closer to 6000lb/in", 3.3.1.1; bisected on ds-reproduce family 7's measure, which reports it)
  # the table extension's rotation (ds_sim.table; section 3.5.3, Figs. 3.42, 3.46; 3.5.4, Fig. 3.52): not in the paper, which measures alpha_g and models none
  table_rotation_frequency: 0.0   # Hz        f_e of its rocking mode; 0: no rotation (alpha_g = 0, a_g = table acceleration); else in [1, 500]. Fitted: 45.0 (config/ps_characterisation_table.yaml), where the extra peak of Fig. 3.42 lands at the paper's ~45 Hz (45.03 Hz with the values below; ds-reproduce family 10 reports it)
  table_rotation_damping: 0.02    # -         zeta_e in [0, 1]: assumed (a bolted steel frame)
  table_percussion_height: 30.0   # m         r = J_O / (m d) > 0 of the rocking body (alpha_g -> a_t / r above f_e; it sets the extra peak's height): assumed; with H below, a_g at the PS base differs from a_t by 4 % rms under the 0.5 g multisine (the paper: "slightly different", Fig. 3.46d)
  table_extension_height: 0.3     # m         H in [0, r): the PS base above the rotation axis (a_g = a_t - H alpha_g): assumed (about a foot of extension frame)

hydraulic:                        # MTS 458 gains (eq. 3.12); knob settings or engineering units
  ke_knob: 1                      # Table 3.7: 12.24 V/in = 481.89 V/m
  kp_knob: 0                      # eq. 3.21 end stop (Table 3.7 has no row 0)
  calibration: table              # 'table' (Table 3.7, interpolated) or 'eq3.21'
  kd: 0.0                         # V*s/m, unused in the paper

sensors:                          # calibration factors, Table 3.2 (engineering unit per volt)
  lvdt: 0.01016                   # m/V       0.4 in/V
  accel: 9.80665                  # m/s^2/V   1 g/V
  delta_p: 3.439105e+6             # Pa/V      498.8 psi/V
  load_cell: 4448.222             # N/V       1000 lb/V

soil:                             # laminar box of chapter 5 (ds_sim.soil.SoilParams); geometry from 5.1, 5.3.1 (plan: 3.2.3)
  depth: 4.7244                   # m         15.5 ft of saturated sand
  layer_thickness: 0.1524         # m         6-in layers, one mass each: 31 in 15.5 ft (the paper: "40 six inch wide laminates", 5.3.1)
  plan_length: 5.0292             # m         16.5 ft inner plan
  plan_width: 2.7432              # m         9 ft
  saturated_density: 1950.0       # kg/m^3    typical loose-medium saturated clean sand (not in the paper)
  water_density: 1000.0           # kg/m^3
  k2max: 35.0                     # -         G_max = 1000 K2max sqrt(sigma'_m) in psf (Seed and Idriss 1970), D_r ~ 50 %
  k0: 0.5                         # -         at-rest earth pressure coefficient
  uniform_vs: 0.0                 # m/s       > 0: a uniform profile of this V_s instead
  reference_strain: 3.52e-4       # -         gamma_ref of the hyperbolic backbone at sigma'_m = 1 atm (Darendeli 2001, clean sand)
  reference_strain_exponent: 0.3483  # -      gamma_ref ~ sigma'_m^n (Darendeli 2001); 0: uniform
  laminate_mass: 0.0              # kg        ring mass per laminate: the box's own, not in the paper
  laminate_friction: 0.0          # N         friction of the ball bearings between laminates (per interface): the box's own
  friction_velocity: 1.0e-3       # m/s       its tanh regularisation
  viscous_damping: 0.01           # -         stiffness-proportional, at the first mode
  ru_alpha: 1.24                  # -         r_u = alpha (W/sigma'_v0)^beta: liquefies at CSR 0.2 (5.4) in 15 cycles (assumed; ds_sim.soil.ru_alpha_for)
  ru_beta: 0.5                    # -
  ru_max: 0.98                    # -         r_u limit (liquefied)
pile:                             # pile group and cap of chapter 5 (ds_sim.laminar_box.PileParams); geometry from 5.1, 5.3.1
  count: 6                        # -         six piles under one cap
  length: 3.2004                  # m         10.5 ft
  embedment: 3.048                # m         10 ft in the sand ("10-ft deep pile-group foundation")
  outer_diameter: 0.033401        # m         1.315 in: 1 in nominal, schedule 80 (ASME B36.10)
  wall_thickness: 0.0045466       # m         0.179 in
  youngs_modulus: 2.0e+11         # Pa        steel
  steel_density: 7850.0           # kg/m^3
  element_length: 0.1524          # m         beam element along the embedment (6 in; head stiffness within 3 % of converged)
  cap_mass: 400.0                 # kg        plates and the AMD's fixed parts: an assumption, not in the paper
  friction_angle: 32.0            # deg       phi' of the sand (API RP 2A p-y curve): assumed, D_r ~ 50 %
  subgrade_modulus: 1.1e+7        # N/m^3     k of the p-y curve, E_py = k z: between Reese et al. (1974) loose and medium submerged sand
  cyclic_factor: 0.9              # -         A of the API p-y curve for cyclic loading
  group_factor: 1.0               # -         p-multiplier of the group (1: no shadowing)
  poisson_ratio: 0.3              # -         for the radiation dashpots (Gazetas and Dobry 1984)
  radiation_damping: 1.0          # -         factor on the radiation dashpots (0: none)
  gap_drag: 1.0                   # -         share of the p-y resistance left in a gap in front of and behind the pile, C_d (Boulanger et al. 1999); 1: no gap (the SFSI scenarios set 0.3)
