# RSPM robot description: the robot of Ahmadi, Kamali Eigoli and Taghvaeipour (Robotica 2024),
# Tables I and II, with the conventions of rspm-model.md (frames, signs, inertia frames).
# Angles in degrees, masses in kg, lengths in m.
# Inertias in g·mm² (the table's unit; x 1e-9 -> kg·m²), about each body's centre of mass,
# expressed in the body frame of rspm-model.md section 3. The table's second "I_x" column is Ixy.
geometry:
  alpha1_deg: 82.92            # proximal link arc angle (Table II)
  alpha2_deg: 82.92            # distal link arc angle (Table II)
  gamma_deg: 60.0              # base normal to actuated axis u_i (Table II)
  eta_deg: [0.0, 120.0, 240.0] # limb placement angles eta_i = 2(i-1)pi/3 (Eq. (1))
bodies:
  proximal:                    # each of the three proximal links
    mass_kg: 0.51131
    com_radius_m: 0.263        # r_p: centre of mass at r_p * unit(u_i + w_i)
    inertia_g_mm2: {Ix: 4396131.49, Iy: 6884522.26, Iz: 2568018.75, Ixy: -1.36, Ixz: -2950428.54, Iyz: 0.76}
  distal:                      # each of the three distal links
    mass_kg: 0.37098
    com_radius_m: 0.192        # r_d: centre of mass at r_d * unit(w_i + v_i)
    inertia_g_mm2: {Ix: 1784927.98, Iy: 2665077.19, Iz: 940077.38, Ixy: -24.83, Ixz: -999800.07, Iyz: -30.13}
  platform:                    # the moving platform (MP)
    mass_kg: 0.52241
    com_m: [0.0, 0.0, -0.10]   # centre of mass in the MP frame: (0, 0, -h), h = 0.10 m
    inertia_g_mm2: {Ix: 1634095.77, Iy: 1634095.77, Iz: 3161487.11, Ixy: 0.0, Ixz: 0.0, Iyz: 0.0}
gravity_m_s2: [0.0, 0.0, -9.81]  # world frame, z up
