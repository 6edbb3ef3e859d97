# Table V, case 3, with the Table IV upper-bound model uncertainty and measurement noise
# (the paper: the observer works "despite the measurement noise and parametric uncertainties").
# Case 3: F0 = -2 N·m instead of the actual 1.8 N·m: the LPM pushes 3.8 N·m the wrong way.
# One file = one Table V case; the three PC runs differ only in what is added to the PC's
# torque against the ankle: nothing, the LPM of Eq. (59), or the RLPM (LPM + the observer of
# Eq. (60), compensation tau_rl - xi_e, Eq. (69) with the sign of rspm_drake/ankle.py).
# Keys and units: rspm_drake/simulation/scenario.py.
name: ankle_case3_uncertain
description: >-
  Plantar/dorsiflexion against the ankle resistance, LPM case 3; the controllers' model
  (and so the LPM's J_a^-T and the observer's model) has every mass and inertia x 1.30 and
  alpha1, alpha2, gamma, eta_2, eta_3 x 1.15; uniform noise of 0.01 % of the peak of |x_d| and
  |xdot_d| on x and xdot.
seed: 1
duration_s: 12.0
robot_file: null               # null: RobotParams.paper() for the plant
plant:
  kind: prototype              # prototype (Drake closed chains, SAP) | explicit
  time_step_s: 0.0005          # s: prototype step; explicit plant: max integration step
  integrator_accuracy: 1.0e-6  # explicit plant only
model:                         # the controllers' model: perturbed(plant robot, ...), no foot
  inertia_scale: 1.30
  kinematic_scale: 1.15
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
ankle:                         # the patient's ankle (scenarios.md); the foot rides on the MP
  actual:                      # the "actual" resistance F the robot must supply
    f0_nm: 1.8                 # F0*, N·m
    k_dorsi_nm_per_deg: 0.04   # Kdf*, theta_a >= 0
    k_plantar_nm_per_deg: 0.36 # Kpf*, theta_a < 0
    damping_nms_per_deg: 0.005 # b
    hysteresis_nm: 0.6         # k_h (Bouc-Wen state z in [-1, 1])
    yield_angle_deg: 4.0       # theta_y
    bouc_wen_beta: 0.5         # beta in [0, 1]
    k_inversion_nm_per_deg: 0.08
    k_axial_nm_per_deg: 0.02
    damping_other_nms_per_deg: 0.005
    foot_mass_kg: 1.05         # in the plant only
    foot_com_m: [0.0, 0.05, -0.05]   # MP frame
    foot_size_m: [0.25, 0.09, 0.07]  # box of the foot's inertia
  lpm_case: 3                  # Table V: F0 = -2 N·m, Kdf = 0.04, Kpf = 0.36 N·m/deg
  observer_gain: 50.0          # K (K I), 1/s
# Gains: the PC's are Table III's (with eps, B and Upsilon from scenarios.md and the proof
# variant of delta_a), the defaults of PcGains in rspm_drake/control/pc.py.
controllers:
  - name: pc_none              # the PC alone
    run_by_default: false      # identical to ankle_case1_uncertain/pc_none: no LPM is used
    kind: pc
    compensation: none
  - name: pc_lpm               # PC + tau_rl (Eq. (59)), "without the observer"
    kind: pc
    compensation: lpm
  - name: pc_rlpm              # PC + tau_rl - xi_e (RLPM)
    kind: pc
    compensation: rlpm
