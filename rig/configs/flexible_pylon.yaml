# The thesis's selected configuration (Chapter 4.3, Table 4.6): APC 15.75x13-3 propeller
# on a flexible rigid-PVC tube 10/8 mm clamped at the pivot, L = 0.135 m.
# SI units; the unit is in every key name. Derived figures (pylon mass, J1p, J2p, I, K = E I / L,
# static tip deflection and rotation, propeller J1 and J2) are computed: `whirl rig show`.
name: flexible_pylon
description: APC 15.75x13-3 on a clamped PVC tube 10/8 mm, L = 0.135 m (thesis Table 4.6)

operating:
  rotor_speed_rpm: 2000            # Chapter 4
  rotation: ccw_from_front         # right-hand propeller (Section 4.1.2)
  free_stream_min_m_s: 7.0
  free_stream_max_m_s: 13.0
  free_stream_step_m_s: 0.1

air:
  density_kg_m3: 1.225             # Table 4.1
  speed_of_sound_m_s: 340.3
  kinematic_viscosity_m2_s: 1.46e-5
  gravity_m_s2: 9.81

propeller:                         # Tables 4.2-4.4
  model: APC 15.75x13-3
  blades: 3
  radius_m: 0.200
  hub_radius_m: 0.01905            # blade root at the external hub radius (38.1 mm diameter)
  hub_inner_diameter_m: 0.00787
  hub_thickness_m: 0.01625
  hub_density_kg_m3: 1700
  blade:
    kind: geometry
    geometry_file: apc_15_75x13_3_geometry.csv
    pitch_m: 0.330
    material: {name: nylon composite, young_Pa: 19.3e9, poisson: 0.34, shear_Pa: 7.2e9, density_kg_m3: 1700}
  airfoil:
    kind: polar
    polar_file: clarky_polars.csv
  finite_blade_correction_C3D: 0.77
  blade_damping:                   # Table 4.1
    traction_N_s_m2: 1.0
    flexion_N_s_m2: 1.75
    torsion_N_s: 0.2

pylon:                             # Table 4.6
  kind: clamped_tube
  material: {name: rigid PVC, young_Pa: 2.8e9, density_kg_m3: 1450}
  outer_diameter_m: 0.010
  inner_diameter_m: 0.008
  length_m: 0.135
  damping_pitch_N_m_s_rad: 0.01    # printed "0.01 N.s/m2"; read as N.m.s/rad (thesis_values.yaml note)
  damping_yaw_N_m_s_rad: 0.01

motor:
  mass_kg: 0.8                     # Table 4.1: everything at the tip except the propeller
  length_m: 0.090                  # L_motor (not printed): reproduces eq. 4.4 static figures

model:
  shape_functions: {in_plane_h: 6, traction_w: 4, out_of_plane_v: 6, torsion_t: 5}   # eq. 4.1
  quadrature_points: 48

aero:
  induced_velocity: bemt
  tip_loss: false
  hub_loss: false
  bemt_r_min_fraction: 0.30        # Section 3.2.2
  bemt_r_max_fraction: 0.98
  compressibility: true
  thrust_stiffness: true
