# The Table IV disturbance row swept in amplitude: the disturbance of scenarios.md (sine
# 0.6 N.m + raised-cosine pulses of 2.0 N.m) scaled as a whole from 0 (the ideal run) to
# twice its calibrated size, with the exact model and no noise.
# Keys and units: rspm_drake/simulation/campaign.py; the base's: rspm_drake/simulation/scenario.py.
name: disturbance_sweep
description: >-
  Plantar/dorsiflexion tracking under the joint-space disturbance of scenarios.md scaled by
  0, 0.25, ..., 2; CTC, SMC, SMC + TDE and PC with the exact model, no noise, 12 s.
base: disturbance              # the shipped Table IV disturbance row
controllers: [ctc, smc, smc_tde, pc]
seed: 3
design:
  kind: grid                   # every level of every factor
factors:
  # relative: the multiplier of both amplitudes (pulse peak and sine) of the base profile
  - {name: disturbance_amplitude, range: [0.0, 2.0], levels: 9, units: relative}
