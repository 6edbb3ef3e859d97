# PID-CTC and CTC over the Table IV box, every body and angle on its own (a small Sobol
# design). Keys and units: rspm_drake/simulation/campaign.py.
name: pid_ctc_box
description: >-
  PID-CTC and CTC with the controllers' model drawn per parameter from the Table IV box,
  noise of 0.01 % on, 4 s.
base: pid_ctc.yaml             # relative to this file's folder
controllers: [pid_ctc, ctc]
seed: 7
duration_s: 4.0
noise: true
design:
  kind: sobol
  samples: 32
uncertainty: table_iv_box       # the factors: the Table IV box per parameter
                               # (rspm_drake/uncertainty/table_iv_box.yaml), each on its own
