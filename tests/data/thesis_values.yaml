# The thesis figures the tests compare against, vendored so that a plain clone checks exactly as much
# as the authors' checkout (tests never read outside the repository).
#
# Source: the master's thesis "Analytical modelling and preliminary design of a small-scale experimental
# whirl flutter demonstrator" (Université de Liège). Every entry names its table, equation or figure; the
# text copy we have carries no page numbers, so `line` is the line of that table's caption (or of the
# sentence giving the value) in the text copy of the thesis (the project's seed text,
# 000_64941a19be4ee29b.txt), so that each number can be found again. SI units (the thesis prints g, mm,
# kg.mm^2, mm^4).

propeller_apc_15_75x13_3:
  mass_kg: 0.120                          # Table 4.3 (line 1794): 120 g
  polar_inertia_J1_kg_m2: 880.01e-6       # Table 4.4 (line 1811): 880.01 kg.mm^2, at the propeller centre, eq. 3.50
  transverse_inertia_J2_kg_m2: 446.32e-6  # Table 4.4 (line 1811): 446.32 kg.mm^2, eq. 3.51

propeller_performance_2000rpm:  # Table D.2 (line 2951, APC data), the rows at 0.92 m/s spacing
  columns: [v_m_s, c_t, c_p, thrust_N, torque_Nm]
  rows:
    - [0.00, 0.1710, 0.0867, 5.966, 0.193]
    - [0.92, 0.1680, 0.0900, 5.860, 0.200]
    - [1.84, 0.1640, 0.0933, 5.722, 0.207]
    - [2.76, 0.1590, 0.0962, 5.546, 0.214]
    - [3.68, 0.1525, 0.0984, 5.320, 0.219]
    - [4.60, 0.1444, 0.0994, 5.037, 0.221]
    - [5.53, 0.1344, 0.0987, 4.688, 0.219]
    - [6.45, 0.1225, 0.0962, 4.272, 0.214]
    - [6.91, 0.1159, 0.0941, 4.042, 0.209]
    - [7.37, 0.1089, 0.0915, 3.798, 0.203]
    - [7.83, 0.1016, 0.0885, 3.544, 0.197]
    - [8.29, 0.0940, 0.0850, 3.280, 0.189]
    - [8.75, 0.0862, 0.0811, 3.007, 0.180]
    - [9.21, 0.0782, 0.0767, 2.727, 0.170]
    - [9.67, 0.0699, 0.0718, 2.440, 0.160]
    - [10.13, 0.0615, 0.0665, 2.147, 0.148]
    - [10.59, 0.0530, 0.0608, 1.849, 0.135]
    - [11.05, 0.0443, 0.0547, 1.547, 0.121]
    - [11.51, 0.0356, 0.0482, 1.240, 0.107]
    - [11.97, 0.0267, 0.0412, 0.931, 0.092]
    - [12.43, 0.0178, 0.0339, 0.621, 0.075]
    - [12.89, 0.0089, 0.0262, 0.310, 0.058]
    - [13.35, 0.0000, 0.0182, 0.000, 0.040]

flexible_pylon:                 # Table 4.6 (line 2032) unless said otherwise
  mass_kg: 5.53e-3                            # 5.53 g
  polar_inertia_J1p_kg_m2: 0.1135e-6          # 0.1135 kg.mm^2
  transverse_inertia_J2p_kg_m2: 33.68e-6      # 33.68 kg.mm^2, about the clamp (eq. 4.8)
  area_moment_m4: 289.81e-12                  # 289.81 mm^4
  stiffness_pitch_yaw_Nm_rad: 6.01            # K = E I / L, eq. 4.6
  static_tip_deflection_m: 10.329e-3          # 10.329 mm, eq. 3.157 with the tip load of eq. 4.4
  static_tip_rotation_deg: 6.846
  inertia_ratio_J1_over_J2p: 26.13            # eq. 4.5, text below Table 4.6 (line 2034)
  uncoupled_pitch_yaw_frequency_hz: 5.22      # eq. 4.9-4.10 (line 2042), cantilever with tip mass 0.92 kg
  v_crit_m_s: 11.4                            # backward whirl mode, Fig. 4.18 (line 2118)
  backward_frequency_range_hz: [1.74, 2.10]   # over 7-13 m/s, Fig. 4.20 (line 2127)
  forward_frequency_range_hz: [3.51, 3.74]    # over 7-13 m/s, Fig. 4.14b (line 2054)

rigid_pylon_springs:            # Tables 4.8 (line 2261) and 4.9 (line 2279), Section 4.4
  mass_kg: 10.31e-3                           # Table 4.9: 10.31 g
  polar_inertia_J1p_kg_m2: 0.2113e-6          # Table 4.9: 0.2113 kg.mm^2
  transverse_inertia_J2p_kg_m2: 62.71e-6      # Table 4.9: 62.71 kg.mm^2
  inertia_ratio_J1_over_J2p: 14.03            # text below Table 4.9 (line 2281)
  pylon_alone_stiffness_Nm_rad: 150.27        # E I / L of the aluminium tube, eq. 4.6 (line 2347)
  example_equivalent_K_Nm_rad: 18.23          # k = 500 N/m, eq. 4.15 (line 2349); this is 2 k L^2 (springs at the tip)
  static_tip: {deflection_m: 0.413e-3, rotation_deg: 0.274}   # Table 4.8, whose two labels are swapped in print
