# The testbed of the dissertation (Tables 3.1-3.7), in SI units.
# Each value carries the paper's original in a comment. Conversions: 1 in = 0.0254 m,
# 1 lb = 4.4482216152605 N, 1 psi = 6894.757293 Pa, 1 lb*s^2/in = 175.126835 kg.
amd:
  proof_mass: 688.2485            # kg        M_t = 3.93 lb*s^2/in (1520 lb)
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

soil:                             # laminar box of chapter 5 (ds_sim.soil.SoilParams); geometry from 5.2
  depth: 4.7244                   # m         15.5 ft of saturated sand
  layer_thickness: 0.1524         # m         6-in laminates (one mass each)
  plan_length: 5.0292             # m         16.5 ft inner plan
  plan_width: 2.7432              # m         9 ft
  saturated_density: 1950.0       # kg/m^3    typical loose-medium saturated clean sand (not in the paper)
  water_density: 1000.0           # kg/m^3
  k2max: 35.0                     # -         G_max = 1000 K2max sqrt(sigma'_m) in psf (Seed and Idriss 1970), D_r ~ 50 %
  k0: 0.5                         # -         at-rest earth pressure coefficient
  uniform_vs: 0.0                 # m/s       > 0: a uniform profile of this V_s instead
  reference_strain: 3.0e-4        # -         hyperbolic backbone (Darendeli 2001, sigma' 10-50 kPa)
  laminate_mass: 0.0              # kg        ring mass per laminate: the box's own, not in the paper
  viscous_damping: 0.01           # -         stiffness-proportional, at the first mode
  ru_alpha: 8.0                   # -         r_u = alpha (W/sigma'_v0)^beta: an assumption, calibrate
  ru_beta: 0.5                    # -
  ru_max: 0.98                    # -         r_u limit (liquefied)
