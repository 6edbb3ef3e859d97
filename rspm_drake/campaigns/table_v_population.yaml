# Table V over a patient population: the PC alone, with the LPM and with the RLPM, against
# actual ankles drawn from the population of scenarios.md ("Patient population for
# campaigns", uniform), around its actual ankle (F0* = 1.8 N.m, Kdf* = 0.04, Kpf* = 0.36
# N.m/deg, k_h = 0.6 N.m, theta_y = 4 deg, foot 1.05 kg). The LPM stays that of case 1: the
# compensation predicts the nominal patient, whoever is in the robot.
# Keys and units: rspm_drake/simulation/campaign.py; the base's: rspm_drake/simulation/scenario.py.
name: table_v_population
description: >-
  Plantar/dorsiflexion against actual ankles drawn from the patient population (Latin
  hypercube), PC with no compensation, LPM and RLPM; nominal model, no noise, 12 s.
base: ankle_case1              # nominal model, no noise, LPM case 1
controllers: [pc_none, pc_lpm, pc_rlpm]
seed: 5
design:
  kind: latin_hypercube        # scipy.stats.qmc.LatinHypercube, random positions in the cells
  samples: 256
factors:                       # absolute: the actual ankle's values, in each name's unit
  - {name: f0_nm, range: [0.5, 3.0], units: absolute}                 # F0*, N.m
  - {name: k_dorsi_nm_per_deg, range: [0.02, 0.08], units: absolute}  # Kdf*
  - {name: k_plantar_nm_per_deg, range: [0.2, 0.6], units: absolute}  # Kpf*
  - {name: hysteresis_nm, range: [0.2, 1.0], units: absolute}         # k_h, N.m
  - {name: yield_angle_deg, range: [2.0, 8.0], units: absolute}       # theta_y, deg
  - {name: foot_mass_kg, range: [0.8, 1.5], units: absolute}          # same box, same com
