# The default patient: an impaired ankle (scenarios.md). ROM per anatomical direction, degrees:
# +phi dorsiflexion / -phi plantarflexion, +theta inversion / -theta eversion,
# +psi adduction / -psi abduction.
patient:
  dorsiflexion_deg: 15.0
  plantarflexion_deg: 25.0
  inversion_deg: 20.0
  eversion_deg: 10.0
  adduction_deg: 15.0
  abduction_deg: 15.0
  protocol_margin_deg: 2.0            # protocols stay this far inside the ROM, degrees
  max_speed_deg_s: 40.0               # deg/s
  interaction_torque_limit_nm: 6.0    # estimated resistance that stops the robot, N·m
  spasm_threshold_nm: 8.0             # resistance read as a spasm or pain, N·m
