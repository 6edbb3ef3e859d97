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
# # 5. Your own controller, your own uncertainty, and their certificates
#
# A lab's controller goes through everything the paper's four laws go through without an
# edit of the toolkit: it is declared once as a `ControlLaw` (its gains, its internal
# state, a compiled tick, its structure for the analysis) and found by an entry point
# (group `rspm_drake.laws`) or by `law: package.module:NAME` in a scenario file.
#
# `examples/rspm_example_laws` is such a package: PID-CTC, computed-torque control with
# integral action, a law the paper does not have. This notebook runs it, derives what the
# analysis needs from its declaration, and certifies it on an uncertainty set of its own.

# %%
import inspect
import sys
from pathlib import Path

import numpy as np
import yaml

import rspm_drake

ROOT = Path(rspm_drake.__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "rspm_example_laws"
sys.path.insert(0, str(EXAMPLE))  # `pip install -e examples/rspm_example_laws` does this for good

from rspm_drake.control.laws import get_law  # noqa: E402

law = get_law("rspm_example_laws.pid:PID_CTC")  # by reference: imported and registered
print(law.title, "| gains:", law.gains_type.__name__, "| state:", law.layout.names)
print(inspect.getsource(law.kernel.py_func))  # its compiled tick

# %% [markdown]
# ## It runs like any law
# On the Drake diagram and on the batch engine, with the same compiled tick:

# %%
from rspm_drake.simulation.batch import simulate_batch  # noqa: E402
from rspm_drake.simulation.run import simulate  # noqa: E402
from rspm_drake.simulation.scenario import load_scenario_file  # noqa: E402

scenario_file = EXAMPLE / "files" / "pid_ctc.yaml"
pid, ctc = load_scenario_file(scenario_file)
for run in (pid, ctc):
    diagram = simulate(run, duration_s=3.0)
    batch = simulate_batch(run, duration_s=3.0)
    print(f"{run.controller.name:8s} max |e| diagram {diagram.metrics.max_error_deg:.5f}°, "
          f"batch {batch.metrics.max_error_deg:.5f}°")  # fmt: skip

# %% [markdown]
# ## What the analysis derives from the declaration
# The static linear feedback at zero error (from the law's acceleration and its
# integral's rate: e⃛ = -Kd ë - Kp ė - Ki e per axis), and from it the error-dynamics
# families the certificates are computed for:

# %%
from rspm_drake.analysis.families import families_of  # noqa: E402
from rspm_drake.analysis.setups import ControllerSetup, law_feedback  # noqa: E402

setup = ControllerSetup.from_scenario(pid)
K, R = law_feedback(setup)
print("K, the feedback of (e, edot, c):\n", np.round(K, 3))
registry, unsupported = families_of([setup])
for name, family in registry.items():
    print(name, "|", family.title, "|", family.structure, "|", family.time)

# %% [markdown]
# ## Your own uncertainty
# Say the lab's robot is machined to tight tolerances: every body's mass and inertia within
# ±10 %, each link angle within ±1° (absolute ranges are in degrees, centre-of-mass
# distances in metres). One file describes it, factor by factor:

# %%
from rspm_drake.model.params import RobotParams  # noqa: E402

robot = RobotParams.paper()
a1, a2 = (float(a) for a in np.degrees([robot.alpha1, robot.alpha2]))
tolerances = {
    "name": "lab_tolerances",
    "description": "machining tolerances of our robot",
    "factors": {
        "proximal_inertia": {"range": [0.9, 1.1]},
        "distal_inertia": {"range": [0.9, 1.1]},
        "platform_inertia": {"range": [0.9, 1.1]},
        "alpha1": {"range": [a1 - 1.0, a1 + 1.0], "units": "absolute"},
        "alpha2": {"range": [a2 - 1.0, a2 + 1.0], "units": "absolute"},
    },
}
with open("lab_tolerances.yaml", "w") as f:
    yaml.safe_dump(tolerances, f)

# %% [markdown]
# ## Its certificates
# `rspm verify --scenario FILE --uncertainty SET.yaml --out DIR` from the command line; here
# from Python, with small sample sets. Each family gets a common quadratic Lyapunov function
# at the set (r = 1), the largest certified radius r of the set scaled about the nominal
# model with the smallest frozen destabilizing radius found, the invariant-ellipsoid
# bound on the error, and the margins of the sampled-data loop.
#
# Every verdict says which set it covers and how: *proved (sampled set)* holds at the
# sampled models and orientations (exact in the inertia factors, where Δ is affine; sampled
# in the angles), *proved on the continuum* for every point of a region (rigorous
# enclosures, branch and bound), *refuted* with a frozen counterexample.

# %%
import dataclasses  # noqa: E402

from rspm_drake.analysis.scenario_verification import (  # noqa: E402
    ScenarioVerifyConfig,
    ellipsoid_findings,
    findings,
    verify_scenario,
)

data = yaml.safe_load(scenario_file.read_text())
data["controllers"] = data["controllers"][:1]  # the PID-CTC only
with open("pid_only.yaml", "w") as f:
    yaml.safe_dump(data, f)
config = dataclasses.replace(
    ScenarioVerifyConfig.quick(), continuum_budget_s=0.0, saturation=None, margin_times=(3.0,)
)
result = verify_scenario("pid_only.yaml", uncertainty_file="lab_tolerances.yaml",
                         config=config, quiet=True)  # fmt: skip
for row in findings(result):
    print(f"{row.title}: {row.verdict}, certified r = {row.radius:.3g}")
print("covers:", findings(result)[0].covers)
for bound in ellipsoid_findings(result):
    print(f"{bound.family}: ‖e‖ <= {bound.gain_deg:.3g}° per rad/s² of mismatch ({bound.verdict})")

# %% [markdown]
# A frozen counterexample of a refuted family is a model of the set and an orientation at
# which the frozen error dynamics is unstable; the report (`report.md`) and `results.json`
# name it. For the whole pipeline, with the continuum covering of the trajectory's tube and
# the saturation analysis, run:
#
# ```bash
# rspm verify --scenario examples/rspm_example_laws/files/pid_ctc.yaml \
#     --uncertainty lab_tolerances.yaml --out verification
# ```
