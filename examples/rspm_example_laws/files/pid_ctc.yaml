# A lab's own controller on the paper's robot: PID-CTC (the rspm-example-laws package,
# found by its entry point `pid_ctc`) beside the paper's CTC, with the nominal model and
# measurement noise, on the explicit plant (pid_box.yaml draws the model from the Table IV
# box around it).
# Keys and units: rspm_drake/simulation/scenario.py.
name: pid_ctc
description: >-
  Plantar/dorsiflexion tracking by PID-CTC and CTC with the nominal model; noise of 0.01 % of
  the peaks of |x_d| and |xdot_d|.
seed: 1
duration_s: 12.0
robot_file: null
plant:
  kind: explicit
  time_step_s: 0.0005
  integrator_accuracy: 1.0e-6
model:
  inertia_scale: 1.0
  kinematic_scale: 1.0
trajectory:
  axis: phi
  amplitude_deg: 20.0
  frequency_hz: 0.25
  ramp_s: 1.0
noise:
  percent_of_peak: 0.01
disturbance:
  enabled: false
limits:
  operating_box_deg: 30.0
  max_error_deg: 10.0
  cond_limit: 20.0
controllers:
  - name: pid_ctc
    kind: pid_ctc              # the entry point's name; or rspm_example_laws.pid:PID_CTC
    period_s: 0.001
    gains: {kp: 225.0, kd: 30.0, ki: 500.0}
  - name: ctc
    kind: ctc
    period_s: 0.001
    gains: {kp: 225.0, kd: 225.0}
