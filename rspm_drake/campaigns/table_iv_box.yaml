# Table IV box, one parameter at a time: the controllers' model with each body's mass and
# inertia within +-30 % and each of alpha1, alpha2, gamma, eta_2, eta_3 within +-15 % of the
# nominal robot, every factor on its own (scenarios.md, "Per-parameter uncertainty for
# campaigns"), the same set `rspm verify --uncertainty` certifies. The paper's upper and
# lower bounds are two corners of this box.
# Keys and units: rspm_drake/simulation/campaign.py; the base's: rspm_drake/simulation/scenario.py.
name: table_iv_box
description: >-
  Plantar/dorsiflexion tracking by CTC, SMC, SMC + TDE and PC with the controllers' model
  drawn per parameter from the Table IV box, measurement noise of 0.01 % on, 12 s.
base: ideal                    # the shipped Table IV baseline: nominal model, no disturbance
controllers: [ctc, smc, smc_tde, pc]
seed: 4                        # the samples' seeds (SeedSequence) and the Sobol scrambling
duration_s: 12.0               # s
noise: true                    # the paper's 0.01 % of the peaks of |x_d| and |xdot_d|
design:
  kind: sobol                  # scrambled Sobol (scipy.stats.qmc), 2^m samples
  samples: 1024
uncertainty: table_iv_box       # the factors: the Table IV box per parameter
                               # (rspm_drake/uncertainty/table_iv_box.yaml), each on its own
