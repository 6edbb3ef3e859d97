# Inversion/eversion (Fig. 18(a)): the same smooth-started sinusoid on theta, A = 15 deg
# (scenarios.md). The paper shows it only as an animation; this project runs it under the
# Table IV upper-bound uncertainty with noise, the hardest of the Table IV conditions.
# One file = one experiment row; `rspm run` runs every controller listed (or the one chosen
# with --controller), each in its own run folder. Keys and units: rspm_drake/scenario.py.
name: inversion_eversion
description: >-
  Inversion/eversion tracking (theta_d = 15 deg s(t) sin(2 pi 0.25 t)) under the upper-bound
  model uncertainty and 0.01 % measurement noise.
seed: 4
duration_s: 12.0
robot_file: null               # null: RobotParams.paper() for the plant
plant:
  kind: prototype              # prototype (Drake closed chains, SAP) | explicit
  time_step_s: 0.0005          # s: prototype step; explicit plant: max integration step
  integrator_accuracy: 1.0e-6  # explicit plant only
model:                         # the controllers' model: perturbed(plant robot, ...)
  inertia_scale: 1.30
  kinematic_scale: 1.15
trajectory:                    # theta_d = A s(t) sin(2 pi f t), s: quintic smooth-step
  axis: theta
  amplitude_deg: 15.0
  frequency_hz: 0.25
  ramp_s: 1.0
noise:
  percent_of_peak: 0.01        # % of max |x_d| (on x) and of max |xdot_d| (on xdot)
disturbance:
  enabled: false
limits:                        # a run crossing these stops and is reported unstable
  operating_box_deg: 30.0
  max_error_deg: 10.0
  cond_limit: 20.0
controllers:                   # Table III gains; phi_b, eps, B, Upsilon from scenarios.md
  - name: ctc
    kind: ctc
    period_s: 0.001
    gains: {kp: 225.0, kd: 225.0}
  - name: smc
    kind: smc
    period_s: 0.001
    gains: {kp: 220.0, kd: 220.0, surface: 1.0, switching: 60.0, boundary_layer: 0.2}
  - name: smc_tde
    kind: smc_tde
    period_s: 0.001
    gains: {kp: 175.0, kd: 175.0, surface: 1.0, switching: 60.0, boundary_layer: 0.2}
  - name: pc
    kind: pc
    period_s: 0.001
    gains: {kp: 220.0, kd: 220.0, adaptation: 300.0, backstepping: 10.0, upsilon: 20.0,
            epsilon: 0.005, variant: proof}
  - name: pc_literal
    kind: pc
    period_s: 0.001
    gains: {kp: 220.0, kd: 220.0, adaptation: 300.0, backstepping: 10.0, upsilon: 20.0,
            epsilon: 0.005, variant: literal}
