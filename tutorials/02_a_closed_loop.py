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
# # 2. A closed loop: a scenario, the Drake diagram and the batch engine
#
# A *scenario file* (`rspm_drake/scenarios/*.yaml`) says everything a run needs: the robot,
# the plant (Drake closed-chain prototype, explicit model, or MuJoCo), the controllers'
# model and its uncertainty, the trajectory, the noise and disturbances, and the
# controllers with their gains. This notebook loads one, looks at the Drake diagram it
# builds, runs it, plots the tracking error, and runs the same loop on the compiled batch
# engine that the Monte Carlo campaigns use.

# %%
import matplotlib.pyplot as plt
import numpy as np

from rspm_drake.simulation.batch import simulate_batch
from rspm_drake.simulation.closed_loop import build_diagram
from rspm_drake.simulation.run import simulate
from rspm_drake.simulation.scenario import load_scenario, paper_scenario_path

path = paper_scenario_path("upper_bound")  # Table IV: the upper-bound model and noise
scenario = load_scenario(path, "pc").with_plant("explicit")
print(scenario.run_name, "on the", scenario.plant.kind, "plant for", scenario.duration_s, "s")
print("the controller's gains:", scenario.controller.gains)

# %% [markdown]
# ## The diagram
# `build_diagram` wires the plant, the noise, the trajectory source and the digital
# controller (a zero-order hold at the control period) with loggers; `ClosedLoop` hands
# back each part by name.

# %%
diagram, loop = build_diagram(scenario)
print([system.get_name() for system in diagram.GetSystems()])
print("the controller:", type(loop.controller).__name__, "every", scenario.controller.period_s, "s")

# %% [markdown]
# ## A run
# `simulate` builds, runs and judges the loop: a run stops early at the first sample out
# of the operating box, past the error limit, or at a badly conditioned pose.

# %%
run = simulate(scenario, duration_s=4.0)
print("stable:", run.stable, " max |e| (deg):", round(run.metrics.max_error_deg, 4))
error_deg = np.degrees(np.linalg.norm(run.x_d - run.x, axis=1))
fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
top.plot(run.t, np.degrees(run.x), label=["φ", "θ", "ψ"])
top.plot(run.t, np.degrees(run.x_d[:, 0]), "k--", lw=0.8, label="φ_d")
top.set_ylabel("deg")
top.legend(ncol=4, fontsize=8)
bottom.plot(run.t, error_deg)
bottom.set_ylabel("‖e‖ (deg)")
bottom.set_xlabel("t (s)")
fig.tight_layout()

# %% [markdown]
# ## The same loop on the batch engine
# The batch engine runs the same law's compiled tick, the explicit plant with fixed-step
# Runge-Kutta, and the same seeded noise, in one compiled loop: about a hundred times
# faster than the diagram. The two agree to well under a thousandth of a degree:

# %%
batch = simulate_batch(scenario, duration_s=4.0)
n = min(len(batch.t), len(run.t))
difference = np.degrees(np.abs(batch.x[:n] - run.x[:n]).max())
print(f"diagram {run.wall_time_s:.2f} s, batch {batch.wall_time_s:.3f} s of wall time")
print("largest |x_batch - x_diagram| (deg):", difference)
assert difference < 1e-3

# %% [markdown]
# ## Your own scenario
# A scenario is plain YAML; `rspm run FILE --out DIR` runs every controller of a file and
# writes one folder per run. Edit a shipped one and load it back: a bad value is refused
# with the field, the value, the allowed range and the line.

# %%
import yaml  # noqa: E402

from rspm_drake.errors import ScenarioError  # noqa: E402
from rspm_drake.simulation.scenario import load_scenario_file  # noqa: E402

data = yaml.safe_load(path.read_text())
data["controllers"] = [c for c in data["controllers"] if c["name"] == "ctc"]
data["controllers"][0]["gains"] = {"kp": 400.0, "kd": 40.0}
mine = "my_scenario.yaml"
with open(mine, "w") as f:
    yaml.safe_dump(data, f)
(mine_run,) = load_scenario_file(mine)
stiffer = simulate_batch(mine_run, duration_s=4.0)
print("CTC with Kp = 400, Kd = 40: max |e| (deg):", round(stiffer.metrics.max_error_deg, 4))

data["controllers"][0]["period_s"] = -0.001
with open(mine, "w") as f:
    yaml.safe_dump(data, f)
try:
    load_scenario_file(mine)
except ScenarioError as error:
    print(error)

# %% [markdown]
# ## Animate it in Meshcat
# `rspm animate` records the Fig. 18 motions in Meshcat and writes self-contained HTML
# files (open one in a browser: play, pause, scrub). From Python, a short one:

# %%
from rspm_drake.reports.animation import record_animation  # noqa: E402

html, animation_run = record_animation("dorsiflexion", "dorsiflexion.html", duration_s=0.6,
                                       overwrite=True)  # fmt: skip
print(html, f"{html.stat().st_size / 1e6:.1f} MB")
