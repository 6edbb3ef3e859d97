# The Table IV box, per parameter (scenarios.md): each body's mass and inertia within ±30 %
# and each of alpha1, alpha2, gamma, eta_2, eta_3 within ±15 % of the nominal robot, every
# factor on its own. Its uniform slice (one inertia and one kinematic factor) is the paper's
# box; the upper- and lower-bound scenarios are two of its vertices.
# Keys and units: rspm_drake/model/uncertainty.py.
name: table_iv_box
description: >-
  The controllers' model with each body's mass and inertia within ±30 % and each kinematic
  angle within ±15 % of the nominal robot, each on its own.
factors:                        # relative: multipliers of the nominal value
  proximal_inertia: {range: [0.70, 1.30]}
  distal_inertia: {range: [0.70, 1.30]}
  platform_inertia: {range: [0.70, 1.30]}
  alpha1: {range: [0.85, 1.15]}
  alpha2: {range: [0.85, 1.15]}
  gamma: {range: [0.85, 1.15]}
  eta_2: {range: [0.85, 1.15]}
  eta_3: {range: [0.85, 1.15]}
