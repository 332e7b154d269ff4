# The de Gaudemaris verification case (thesis Section 3.1.12, Table 3.1): a four-bladed rotor of
# uniform blades with a linear lift model and no induced velocity. Table 3.1 does not give the pylon's
# length and inertia; the values below are ours (a W-WING-like nacelle) and only set the scale of the
# dimensionless stiffness K_bar = K / (J_tot Omega^2). Pitch and yaw stiffness are swept by `whirl map`.
name: gaudemaris_test_case
description: de Gaudemaris test case, Table 3.1 (4 uniform blades, R = 1.2 m, Omega = 157 rad/s, V = 150 m/s)

operating:
  rotor_speed_rpm: 1499.239565     # 157 rad/s
  rotation: ccw_from_front
  free_stream_min_m_s: 150.0
  free_stream_max_m_s: 150.0
  free_stream_step_m_s: 1.0

air:
  density_kg_m3: 1.225
  speed_of_sound_m_s: 340.3
  kinematic_viscosity_m2_s: 1.46e-5
  gravity_m_s2: 9.81

propeller:
  model: de Gaudemaris test rotor
  blades: 4
  radius_m: 1.2
  hub_radius_m: 0.0
  blade:
    kind: uniform_beam
    chord_m: 0.15
    linear_mass_kg_m: 1.0715
    section_polar_inertia_kg_m: 8.407e-4
    EI_out_of_plane_N_m2: 8000
    EI_in_plane_N_m2: 12000
    ES_N: 1.5e8
    GI_torsion_N_m2: 800
    twist: free_stream             # gamma = atan(V / (Omega r))
  airfoil:
    kind: linear
    lift_slope_1_rad: 6.2832
    zero_lift_angle_rad: 0.0
    drag_coefficient: 0.0
    moment_coefficient: 0.0
  finite_blade_correction_C3D: 1.0
  blade_damping:
    traction_N_s_m2: 0.0
    flexion_N_s_m2: 0.0
    torsion_N_s: 0.005

pylon:
  kind: lumped
  length_m: 0.5                    # not in Table 3.1 (ours)
  inertia_kg_m2: 10.0              # not in Table 3.1 (ours)
  polar_inertia_kg_m2: 0.0
  stiffness_pitch_Nm_rad: 2.0e6
  stiffness_yaw_Nm_rad: 2.0e6
  damping_pitch_N_m_s_rad: 0.0
  damping_yaw_N_m_s_rad: 0.0

motor:
  mass_kg: 0.0
  length_m: 0.0

model:
  shape_functions: {in_plane_h: 4, traction_w: 2, out_of_plane_v: 4, torsion_t: 3}   # Table 3.1
  quadrature_points: 48

aero:
  induced_velocity: none           # V_a = V_t = 0 (Table 3.1)
  tip_loss: false
  hub_loss: false
  compressibility: false
  thrust_stiffness: true
