# The robot's actuator and workspace limits (scenarios.md, "Limits, patients and populations").
robot_limits:
  peak_torque_nm: 12.0          # per motor, N·m
  continuous_torque_nm: 5.0     # per motor, RMS over continuous_window_s, N·m
  continuous_window_s: 10.0     # s
  torque_slew_nm_per_s: 1000.0  # per motor, N·m/s
  joint_speed_rad_s: 4.0        # actuated joints, rad/s
  operating_box_deg: 30.0       # |phi|, |theta|, |psi|, degrees
  cond_limit: 20.0              # cond(J_sigma)
