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
  # Structural model: torsion_spring = the thesis's rigid pylon on K = E I / L (eq. 4.6), the masses at
  # the tube end; beam = the clamped tube as finite elements with the tip bodies below (predictions/structure.py).
  model: torsion_spring
  # --- model: beam only. ESTIMATES (not measured) are marked estimate: true; the thesis gives the total
  # tip mass (0.8 kg, Table 4.1), the motor's mass and size (Table 5.2: 496 g, 50 mm x 102 mm), the 30 mm
  # insertion of the tube into the PETG motor support and its 5 mm wall (Section 5.4.2). The free tube is
  # length_m long; offsets are measured from its end (the motor support's rear face) towards the propeller;
  # the propeller hub sits motor.length_m = 0.090 m beyond it.
  clamp_compliance_rad_N_m: 0.005  # estimate: U-clamps on PVC, 3 % of the tube's own L / E I (the ground test fits it)
  elements: 8                      # 0.06 % on the first frequency (tests/predictions/test_beam.py)
  modal_damping_ratio_1: null      # null: the thesis's C_theta as a ratio (1.55 %)
  modal_damping_ratio_2: null      # null: as the first pair
  tip_bodies:
    # motor: solid cylinder 50 x 102 mm, m (3 r^2 + l^2) / 12 and m r^2 / 2; its armature, the propeller
    # adapter and the magnet support spin with the rotor: the drive's devices.pwm.motor.rotor_inertia_kg_m2
    - {name: motor, mass_kg: 0.496, offset_m: 0.035, transverse_inertia_kg_m2: 5.1e-4,
       polar_inertia_kg_m2: 1.55e-4, spin_inertia_kg_m2: 5.0e-5, estimate: true}
    # PETG support (60/50 mm shell, 130 mm), its two metal clamps, sleeve, tachometer support: the rest of 0.8 kg
    - {name: motor support and fittings, mass_kg: 0.283, offset_m: 0.030, transverse_inertia_kg_m2: 4.6e-4,
       polar_inertia_kg_m2: 2.2e-4, estimate: true}
    # steel propeller adapter (34 mm, Table 5.3) and the magnet support, between the motor and the hub
    - {name: propeller adapter and magnet support, mass_kg: 0.021, offset_m: 0.075, transverse_inertia_kg_m2: 2.0e-6,
       polar_inertia_kg_m2: 1.0e-6, estimate: true}

motor:
  mass_kg: 0.8                     # Table 4.1: everything at the tip except the propeller
  length_m: 0.090                  # L_motor (not printed): reproduces eq. 4.4 static figures; the beam's hub offset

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

# Devices (drivers/, docs/protocols.md): backends by URL. sim:// runs the digital twin; on the rig use e.g.
#   pwm: serial:///dev/ttyACM0?baud=115200   tach: serial:///dev/ttyACM1?baud=115200
#   accel: can://socketcan/can0               tunnel: manual:// (operator) or serial:///dev/ttyUSB0
devices:
  pwm:                             # PWM speed controller (Section 5.4.3, Table 5.4)
    url: sim://
    supply_V: 24.0                 # 12-48 V systems; the motor takes 12-24 V (Table 5.2)
    max_duty_percent: 90.0
    slew_limit_percent_s: 20.0     # driver-side ramp of the duty
    heartbeat_period_s: 0.2
    heartbeat_timeout_s: 1.0       # the controller drops the PWM to 0 after 1 s of host silence
    timeout_s: 0.05
    retries: 3
    motor:                         # brushed DC motor (Table 5.2); k_e: 6000 rpm no-load at 24 V
      back_emf_V_s_rad: 0.0382
      resistance_ohm: 0.6
      rotor_inertia_kg_m2: 5.0e-5
      propeller_inertia_kg_m2: 880.01e-6   # J1, eq. 3.50
      friction_Nm: 0.005
      viscous_Nm_s_rad: 1.0e-5
  tach:                            # magnetic tachometer, three magnets (Section 5.6)
    url: sim://
    magnets_per_rev: 3
    average_revs: 4                # whole revolutions (120 ms at 2000 rpm): unequal magnet spacing cancels
    tolerance_fraction: 0.35
    loss_periods: 4.0
    min_rpm: 150.0
    max_rpm: 9000.0                # sensor limit (Section 5.6)
    timeout_s: 0.5
  accel:                           # two 3-axis accelerometers on the motor support (CAN)
    url: sim://
    sample_rate_hz: 500.0
    pitch_axis: z                  # sensor axis along the vertical (pitch motion)
    yaw_axis: y                    # sensor axis along the lateral (yaw motion)
    fit: rotation_translation      # least squares a = c + r alpha: removes gravity and tilt
    gravity_m_s2: 9.81
    time_frame_every: 100
    timeout_s: 0.5
    bitrate: 500000
    nodes:                         # positions: distance ahead of the pivot along the pylon axis; both on the motor
      # support, which starts at the tube's free end (0.135 m): a sensor on the tube would bend with it (beam model)
      - {node_id: 1, position_m: 0.140, sensitivity_lsb_per_g: 8192.0, offset_lsb: [0.0, 0.0, 0.0], axis_signs: [1, 1, 1]}
      - {node_id: 2, position_m: 0.220, sensitivity_lsb_per_g: 8192.0, offset_lsb: [0.0, 0.0, 0.0], axis_signs: [1, 1, 1]}
  tunnel:                          # ULiege wind tunnel, test section 1 (Table 5.1)
    url: sim://
    pitot_coefficient: 1.0
    ambient_pressure_Pa: 101325.0  # with 288.15 K: rho = 1.225 kg/m3 (Table 4.1)
    ambient_temperature_K: 288.15
    min_speed_m_s: 2.0             # Table 5.1
    max_speed_m_s: 40.0            # open loop
    settle_tolerance_m_s: 0.1
    settle_hold_s: 3.0
    settle_timeout_s: 180.0

# Digital twin (drivers/sim): how the simulated rig may differ from the nominal one above.
sim:
  seed: 0
  model: auto                      # predictions.model.build_model, or the 2-DOF stand-in if it cannot be built
  stiffness_scale: 1.0             # true / nominal pylon stiffness (an unknown truth for the analysis)
  damping_scale: 1.0               # true / nominal pylon damping
  tunnel: {time_constant_s: 4.0, turbulence_intensity: 0.0015, turbulence_time_scale_s: 0.05, gust_scale: 1.0}   # Table 5.1: 0.15 %
  tach: {spacing_error_deg: [0.0, 1.5, -1.0], jitter_s: 2.0e-5}
  accel: {noise_m_s2: 0.005, vibration_1p_m_s2: 0.02, vibration_3p_m_s2: 0.01}
  whirl: {amplitude_limit_rad: 0.05}
  # The twin is not the prediction (issue 11): the truth is the clamped tube as finite elements with the
  # estimated tip bodies above (pylon.model: beam), while the prediction starts from the thesis model
  # (pylon.model: torsion_spring); the campaign's ground test updates the beam model before the tunnel steps.
  truth: {pylon_model: beam}
