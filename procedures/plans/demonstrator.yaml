# The demonstrator's default campaign (thesis Chapter 4-5): APC 15.75x13-3 at 2000 rpm on the
# flexible PVC pylon, tunnel speed stepped from 7 to 13 m/s. The backward whirl mode is predicted to
# go unstable near 11.4 m/s (Fig. 4.18). The campaign's purpose is to reach that onset, so:
# - the damping limit is just above zero: the first step whose backward mode is identified at or
#   below 0.2 % sends the rig SAFE (just past the onset, where the growth is still slow);
# - the V_crit margins are negative: the run may go up to 0.3 m/s past the predicted / extrapolated
#   V_crit; ASSESS stops the campaign before a step beyond that, and an interlock trips if the
#   tunnel gets there anyway; the steps shrink to half the margin to the lower V_crit (step_rule);
# - the ground test (tunnel off) updates the structural model first;
# - the acceleration limits catch a fast-growing oscillation within one tick (well above a tap's
#   response, about 1.5 rad/s2 RMS).
# SI units; the unit is in every key name. Override a key with `whirl run ... --set plan.KEY=VALUE`.
name: demonstrator
description: flexible pylon, 2000 rpm, 7-13 m/s in 0.5 m/s steps, automatic taps

rotor:
  speed_rpm: 2000                  # Chapter 4 (null: the rig file's operating.rotor_speed_rpm)
  tolerance_rpm: 10                # +-0.5 %: the speed controller's steady-state band
  settle_time_s: 3.0
  spin_up_timeout_s: 60

tunnel:
  steps:
    range: {start_m_s: 7.0, stop_m_s: 13.0, step_m_s: 0.5}
  tolerance_m_s: 0.15
  settle_time_s: 5.0
  settle_average_s: 1.0             # the band on the pitot's 1 s mean: its turbulence averaged, the tunnel's lag seen
  step_rule: {fraction_of_margin: 0.5, min_step_m_s: 0.2}   # near V_crit a step is at most half the margin
  settle_timeout_s: 120

ground_test:                       # tunnel off, before the tunnel steps (issue 11; thesis Section 6.3)
  rotor_speeds_rpm: [0, 1000, 1500, 2000]   # rotor still (pitch/yaw modes), then the whirl split against rpm
  settle_time_s: 3.0
  dwell_s: 15.0                    # a tap and 15 s at each: ~30 cycles of the pylon modes
  update_model: true               # fit the beam model (clamp stiffness, tip and spin inertia, modal damping)
  on_update_failure: trip          # no verified model, no tunnel steps (keep_prior: go on with the prior)
# hold_points: {above_fraction_of_v_crit: 0.8, timeout_s: 600}   # the operator clears each speed with 'go'
# checklist: {items: ["pylon clamp torqued", "exciter armed", "tunnel area clear"]}

acquisition:
  dwell_s: 30.0                    # ~60 cycles of the 2 Hz backward mode
  excitation:
    kind: sim_tap                  # ambient | operator_tap | sim_tap (the twin's exciter)
    taps: 1
    impulse_N_m_s: 0.004           # ~1 deg pylon-tip amplitude on a 0.0173 kg.m2 tip inertia
    axis: both
  max_holds: 1
  max_damping_std: 0.01
  method: auto
  band_hz: [0.8, 6.0]              # both whirl modes (1.7-2.1 and 3.5-3.7 Hz, Fig. 4.20/4.14)

# steps:                           # per-step overrides, e.g. a longer window near V_crit
#   - {v_m_s: 11.0, dwell_s: 45}
#   - {v_m_s: 7.0, excitation: {kind: operator_tap}}

limits:
  accel_rms_rad_s2: 4.0            # whirl-band RMS over accel_window_s: a tap stays well below
  accel_peak_rad_s2: 10.0
  accel_window_s: 1.0
  accel_band_hz: [0.5, 8.0]        # the 1P (33 Hz) and 3P (100 Hz) rotor lines are filtered out
  rpm_band_rpm: [1950, 2050]
  overspeed_rpm: 2300
  rpm_persistence_s: 0.5
  tach_timeout_s: 0.5
  accel_stale_s: 0.25
  accel_lost_samples_max: 0
  tunnel_over_plan_m_s: 0.5
  min_damping_ratio: 0.002         # 0.2 %: at the onset (see the header)
  margin_predicted_v_crit_m_s: -0.3   # may go up to 0.3 m/s past the predicted V_crit (the ground test's
  margin_extrapolated_v_crit_m_s: -0.3 # updated one: within 0.03 m/s of the twins' truth, benchmarks/campaign_variants.py)

# interlocks:                      # every interlock is on; switching one off is explicit and recorded:
#   margin_extrapolated_v_crit: {enabled: false}

safety:
  tick_s: 0.02                     # trip-to-motor-command <= tick_s + persistence of the interlock
  motor_ramp_down_s: 0.0           # STOP at once: the rotor's inertia already makes the thrust fade
                                   # smoothly (omega = omega0 / (1 + t / 1 s) from 2000 rpm), so a ramp
                                   # would only keep the motor driving longer
  stopped_rpm: 60                  # SAFE = rotor below 60 rpm, proven by the tachometer: 0.02 J of kinetic
                                   # energy (1/1000 of the 20 J at 2000 rpm), blade tips at walking pace
                                   # (1.3 m/s), and the bearing friction stops it within about a second
  rest_tunnel_m_s: 1.0             # and the tunnel below 1 m/s by the pitot: above its 0.3 m/s noise floor,
                                   # and too slow to windmill the propeller against its bearing friction
  rest_timeout_s: 60               # coast-down from 2000 rpm with the tunnel coming down: ~20 s on the twin
  preflight_timeout_s: 5
  prediction_timeout_s: 300        # the flexible-blade prediction takes a few seconds
  assess_timeout_s: 60
