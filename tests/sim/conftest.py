"""Fixtures for the simulation tests: tiny scenes, short horizons, module-scoped environments.

Tests marked ``slow`` (success rates over many seeds) run only with ``STEPSTL_SLOW=1``.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from stepstl.sim.scenario import scenario_from_dict

ONE_CUBE = {
    "name": "one_cube",
    "objects": [
        {"name": "red_cube", "kind": "cube", "color": "red", "position": [0.0, 0.32],
         "randomize": {"x": 0.02, "y": 0.02, "yaw": 0.6}},
        {"name": "plate", "kind": "plate", "color": "white", "position": [0.17, 0.38]},
    ],
}


def pytest_configure(config) -> None:
    config.addinivalue_line("markers", "slow: long success-rate checks (STEPSTL_SLOW=1 to run)")


def pytest_collection_modifyitems(config, items) -> None:
    if os.environ.get("STEPSTL_SLOW") == "1":
        return
    skip = pytest.mark.skip(reason="slow; set STEPSTL_SLOW=1 to run")
    here = Path(__file__).parent
    for item in items:  # conftest hooks see the whole session: touch only this directory
        if "slow" in item.keywords and here in Path(item.path).parents:
            item.add_marker(skip)


@pytest.fixture(scope="session")
def one_cube():
    """A scenario with one cube and a plate."""
    return scenario_from_dict(ONE_CUBE, source="tests")
