# Uncertainty of the demonstrator's prediction inputs (the default of `whirl uq flexible_pylon`).
# Each input: a rig key (several joined by commas are set together) and a distribution about the rig's
# value, in the syntax of --vary: normal:S[%], uniform:H[%], uniform:LO:HI, lognormal:C[%]
# (S a standard deviation, H a half-width, C a coefficient of variation; % relative to the rig's value).
# Every range gives its reason. Figures quoted from predictions/data/README.md unless said otherwise.
# To extend (e.g. the tip bodies' inertias and the beam pylon's clamp compliance once the rig file
# describes them, issue 11), add a key with its distribution and its reason.
description: demonstrator (thesis Table 4.6) - reconstructed propeller data, PVC pylon, tip mass

inputs:
  # Chord scale: the planform is APC 14x13's c/R shape at scale 1, from C_3D = 0.77 (eq. A.6), whose two
  # printed digits admit 0.995-1.05; APC's Reynolds number at 0.75 R (Tables D.1/D.2) implies 0.90.
  propeller.blade.chord_scale: uniform:0.90:1.05

  # Twist scale: the twist is the 13-in helix plus 2.1 deg; the measured APC 14x13 angles (UIUC) lie 2-9 %
  # above its 13-in helix over 0.3-0.9 R (whether from chord line or flat bottom is not stated): 5 %.
  propeller.blade.twist_scale: normal:5%

  # Lift slope: 0..5 deg slope at Re 5e4 is 7.23 /rad (NeuralFoil n_crit 7, used), 7.95 (n_crit 9) and
  # 8.22 (XFOIL, the thesis's source): up to +14 %; the transition criterion is the unknown: 7 %.
  propeller.airfoil.lift_slope_scale: normal:7%

  # Zero-lift angle: at Re 5e4 it is -1.43 deg (n_crit 7), -0.29 deg (n_crit 9), -0.23 deg (XFOIL),
  # 1.2 deg apart: one sigma 0.6 deg = 0.0105 rad.
  propeller.airfoil.zero_lift_shift_rad: normal:0.0105

  # Pylon stiffness K = E I / L through the modulus: the thesis takes 2.8 GPa (Table 4.6) unmeasured;
  # rigid PVC spans about 2.4-4.1 GPa by grade and temperature, and the clamp's compliance lowers K
  # further. Lognormal keeps E > 0; 12 % gives 2.3-3.4 GPa (5-95 %).
  pylon.material.young_Pa: lognormal:12%

  # Pylon damping: the thesis's printed 0.01 "N.s/m2" (read as N.m.s/rad, about 1.5 % of critical) was not
  # measured (Section 6.3 lists it as future work); V_crit moves from 9.8 to 12.2 m/s between 0.5 and 2 %
  # (issue 11). A 50 % coefficient of variation spans about 0.7-3.3 % of critical (5-95 %). The tube is
  # axisymmetric: pitch and yaw damping are set together.
  pylon.damping_pitch_N_m_s_rad,pylon.damping_yaw_N_m_s_rad: lognormal:50%

  # Tip inertia: Table 4.1 gives 0.8 kg for everything at the tip; the model lumps it at the tube end,
  # where its inertia m L^2 is less certain than its mass (the motor's centre of mass is estimated about
  # 0.035 m beyond the tube end, issue 11). 10 % on the mass stands in for that until the rig file
  # describes the tip bodies; only motor.mass_kg enters the model today.
  motor.mass_kg: normal:10%
