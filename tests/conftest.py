import numpy as np
import pytest
import yaml

from rspm_drake.model.params import RobotParams, perturbed


@pytest.fixture(scope="session")
def paper():
    return RobotParams.paper()


ROBOTS = {
    "paper": lambda: RobotParams.paper(),
    "upper": lambda: perturbed(RobotParams.paper(), inertia_scale=1.3, kinematic_scale=1.15),
    "lower": lambda: perturbed(RobotParams.paper(), inertia_scale=0.7, kinematic_scale=0.85),
}


@pytest.fixture(scope="session", params=list(ROBOTS))
def robot(request):
    """The paper's robot and the Table IV upper/lower-bound models: identities hold for all."""
    return ROBOTS[request.param]()


def random_states(seed: int, n: int, box_deg: float = 25.0, rate: float = 1.0):
    rng = np.random.default_rng(seed)
    return np.radians(rng.uniform(-box_deg, box_deg, (n, 3))), rng.uniform(-rate, rate, (n, 3))


def assert_scenario_error(data: dict, field: str, tmp_path) -> None:
    """Loading ``data`` as a scenario file raises ScenarioError naming ``field`` and the file."""
    from rspm_drake.errors import ScenarioError
    from rspm_drake.simulation.scenario import load_scenario_file

    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ScenarioError, match=field) as info:
        load_scenario_file(path)
    assert str(path) in str(info.value)


@pytest.fixture(autouse=True, scope="session")
def _result_cache(tmp_path_factory):
    """The suite's own result cache (``rspm_drake.cache``), empty at the start: no test reuses
    a result of the developer's runs, and none leaves an entry behind."""
    import os

    os.environ["RSPM_CACHE_DIR"] = str(tmp_path_factory.mktemp("rspm_cache"))
    yield
