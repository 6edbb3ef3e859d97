"""What the suite needs of the machine it runs on. A developer's machine may lack an optional
extra (its tests skip, saying so); the CI machine may not: ``.ci/run`` sets
``RSPM_REQUIRE_EXTRAS=1`` and then a missing extra fails here instead of skipping
silently elsewhere."""

import importlib.util
import os

import pytest
from test_animation import CHROMIUM

REQUIRED = os.environ.get("RSPM_REQUIRE_EXTRAS") == "1"
# module -> how to get it (the tests that need it skip without it)
EXTRAS = {
    "mujoco": "the MuJoCo extra: pip install -e '.[mujoco]' (the MuJoCo plant, the MJCF check)",
    "slycot": "a dependency: pip install slycot (the multiloop disk margins)",
}


@pytest.mark.skipif(not REQUIRED, reason="RSPM_REQUIRE_EXTRAS is not 1 (not the CI machine)")
@pytest.mark.parametrize("module", sorted(EXTRAS))
def test_the_ci_machine_has_every_extra(module):
    assert importlib.util.find_spec(module) is not None, f"{module} is missing: {EXTRAS[module]}"


@pytest.mark.skipif(not REQUIRED, reason="RSPM_REQUIRE_EXTRAS is not 1 (not the CI machine)")
def test_the_ci_machine_has_a_headless_browser():
    assert CHROMIUM.exists(), f"no Chromium at {CHROMIUM}: apt-get install chromium"
