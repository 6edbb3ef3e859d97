# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 4. A campaign: many uncertain models, one table, and the certificates beside it
#
# A *campaign file* (`rspm_drake/campaigns/*.yaml`) draws the factors of a base scenario
# (the controllers' model factor by factor, the ankle, the noise, ...) by a design (Sobol,
# Latin hypercube, grid, the vertices of a box) and runs every sample with each controller
# on the compiled batch engine, in chunks (a local Dask cluster by default; resumable, one
# Parquet file per chunk). `rspm campaign FILE --out DIR` also writes a report.
#
# Here: 64 models of the Table IV box drawn per parameter, CTC and PC, in this process; the
# table as a pandas DataFrame; and the samples placed in the scaled sets whose certified
# radius tutorial 3 computes.

# %%
import matplotlib.pyplot as plt
import numpy as np
import yaml

from rspm_drake.model.uncertainty import load_uncertainty
from rspm_drake.simulation.campaign import (
    campaign_from_dict,
    sample_scenario,
    shipped_campaign_path,
)
from rspm_drake.simulation.campaign_run import run_campaign

data = yaml.safe_load(shipped_campaign_path("table_iv_box").read_text())
data.update(controllers=["ctc", "pc"], duration_s=6.0)
data["design"]["samples"] = 64
spec = campaign_from_dict(data, folder=shipped_campaign_path("table_iv_box").parent)
print(spec.name, "| factors:", list(spec.factor_names))
table = run_campaign(spec, "campaign", scheduler="inprocess", progress=False)
table.head()

# %% [markdown]
# ## The table
# One row per (sample, controller): the factors' values, the metrics of the run, whether it
# stayed stable and why not.

# %%
print(table.groupby("controller")[["max_error_deg", "mean_error_deg"]].describe().round(3).T)
fig, ax = plt.subplots(figsize=(6, 3.5))
for controller, rows in table.groupby("controller"):
    ax.hist(rows["max_error_deg"], bins=20, alpha=0.6, label=controller)
ax.set_xlabel("max ‖e‖ (deg)")
ax.set_ylabel("samples")
ax.legend()

# %% [markdown]
# ## Which factor matters
# The rank correlation of each factor with CTC's max error, beside the level a correlation
# of independent samples stays under (about 2/√n): with so few samples, only a factor above
# it stands out. The campaign report gives first-order Sobol indices (SALib).

# %%
ctc = table[table.controller == "ctc"]
correlation = ctc[list(spec.factor_names)].corrwith(ctc["max_error_deg"], method="spearman")
print(correlation.sort_values(key=np.abs, ascending=False).round(2))
print(f"noise level 2/sqrt(n) = {2.0 / np.sqrt(len(ctc)):.2f}")

# %% [markdown]
# ## Beside the certificates
# Each sample is a point of the uncertainty set; its *radius* is the smallest r for which
# the set scaled by r about the nominal model holds it. A certificate proved up to radius r*
# says nothing about the samples beyond r*, and must never hold an unstable sample inside
# (the campaign report checks this; so does the test suite).

# %%
box = load_uncertainty()  # the Table IV box per parameter
radius = np.array(
    [box.radius_of(sample_scenario(spec, int(i), "ctc").model.scales()) for i in ctc["sample"]]
)
print(f"sample radii: {radius.min():.2f} to {radius.max():.2f}; stable: {ctc['stable'].mean():.0%}")
fig, ax = plt.subplots(figsize=(6, 3.5))
ax.scatter(radius, ctc["max_error_deg"], c=np.where(ctc["stable"], "C0", "C3"), s=12)
ax.set_xlabel("radius of the sample in the Table IV box")
ax.set_ylabel("CTC max ‖e‖ (deg)")
assert (radius <= 1.0 + 1e-12).all()  # every sample lies in the box
