# Table IV, row 3: external joint-space disturbance, nominal model, no noise (scenarios.md;
# the paper's Fig. 17(a) is not published numerically: sinusoid + human-like pulses).
# One file = one experiment row; `rspm run` runs every controller listed (or the one chosen
# with --controller), each in its own run folder. Keys and units: rspm_drake/simulation/scenario.py.
name: disturbance
description: >-
  Plantar/dorsiflexion tracking with the exact model and no noise, under the joint-space
  disturbance of scenarios.md added to the motor torques.
seed: 3
duration_s: 12.0
robot_file: null               # null: RobotParams.paper() for the plant
plant:
  kind: prototype              # prototype (Drake closed chains, SAP) | explicit
  time_step_s: 0.0005          # s: prototype step; explicit plant: max integration step
  integrator_accuracy: 1.0e-6  # explicit plant only
model:                         # the controllers' model: perturbed(plant robot, ...)
  inertia_scale: 1.0
  kinematic_scale: 1.0
trajectory:                    # phi_d = A s(t) sin(2 pi f t), s: quintic smooth-step
  axis: phi
  amplitude_deg: 20.0
  frequency_hz: 0.25
  ramp_s: 1.0
noise:
  percent_of_peak: 0.0         # % of max |x_d| (on x) and of max |xdot_d| (on xdot)
disturbance:                   # d_i = a_s sin(2 pi f_s t + 2 pi (i-1)/3) + pulses, N.m
  enabled: true
  sine_amplitude_nm: 0.6
  sine_frequency_hz: 0.5
  pulse_amplitude_nm: 2.0      # raised-cosine pulses of width pulse_width_s, centred on
  pulse_width_s: 0.2           # the times below (one list per joint)
  pulse_times_s: [[3.0, 7.5], [4.5, 9.0], [6.0, 10.5]]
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
  - name: pc
    kind: pc
    period_s: 0.001
  - name: pc_literal
    kind: pc
    period_s: 0.001
    gains: {variant: literal}  # delta_a = -h - etâ ⊙ s(h): Eqs. (53), (56) as printed
  - name: smc_tde              # absent from the paper's disturbance row; runnable
    kind: smc_tde
    period_s: 0.001
    run_by_default: false
