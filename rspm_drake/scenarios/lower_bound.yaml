# Table IV, row 2: lower-bound model uncertainty with measurement noise (scenarios.md).
# One file = one experiment row; `rspm run` runs every controller listed (or the one chosen
# with --controller), each in its own run folder. Keys and units: rspm_drake/simulation/scenario.py.
name: lower_bound
description: >-
  Plantar/dorsiflexion tracking; the controllers' model has every mass and inertia x 0.70 and
  alpha1, alpha2, gamma, eta_2, eta_3 x 0.85; uniform noise of 0.01 % of the peak of |x_d| and
  |xdot_d| on x and xdot.
seed: 2
duration_s: 12.0
robot_file: null               # null: RobotParams.paper() for the plant
plant:
  kind: prototype              # prototype (Drake closed chains, SAP) | explicit
  time_step_s: 0.0005          # s: prototype step; explicit plant: max integration step
  integrator_accuracy: 1.0e-6  # explicit plant only
model:                         # the controllers' model: perturbed(plant robot, ...)
  inertia_scale: 0.70
  kinematic_scale: 0.85
trajectory:                    # phi_d = A s(t) sin(2 pi f t), s: quintic smooth-step
  axis: phi
  amplitude_deg: 20.0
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
# Gains: Table III's (with phi_b, eps, B and Upsilon from scenarios.md) are the defaults of
# each law's gains dataclass (CtcGains, SmcGains, SmcTdeGains, PcGains in
# rspm_drake/control/ctc.py, smc.py, tde.py, pc.py); a controller's `gains:` lists only
# what differs from them.
controllers:
  - name: ctc
    kind: ctc
    period_s: 0.001
  - name: smc
    kind: smc
    period_s: 0.001
  - name: smc_tde
    kind: smc_tde
    period_s: 0.001
  - name: pc
    kind: pc
    period_s: 0.001
  - name: pc_literal
    kind: pc
    period_s: 0.001
    gains: {variant: literal}  # delta_a = -h - etâ ⊙ s(h): Eqs. (53), (56) as printed
