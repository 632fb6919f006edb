"""The world's tabletop scene and the simulator's tabletop stay one scene.

``stepstl.world.tabletop_scene()`` (``src/stepstl/world/scenes/tabletop.yaml``) is what task specs
are checked and compiled against; the simulator's ``tabletop`` scenario
(``src/stepstl/sim/scenarios/tabletop.yaml``) is where they run. If either file drifts, a spec
that checks cleanly may leave the arm's reach, or its keep-out checks may be about a stove that
is somewhere else. Edit both files together.
"""

from __future__ import annotations

import math

import pytest

from stepstl.sim import load_scenario, make_env
from stepstl.world import Scene, tabletop_scene

SIZE_TOL = 0.001  # m: the world file rounds sizes to the millimetre
POSE_TOL = 0.025  # m: the scenario randomizes positions by up to 1.5 cm around nominal
NOMINAL_TOL = 0.001  # m: the world file copies the scenario's nominal positions


@pytest.fixture(scope="module")
def world() -> Scene:
    return tabletop_scene()


@pytest.fixture(scope="module")
def observed() -> Scene:
    env = make_env("tabletop")
    env.reset(seed=0)
    yield env.observe()
    env.close()


def test_same_entities_roles_and_labels(world: Scene, observed: Scene) -> None:
    assert sorted(world.names) == sorted(observed.names)
    for name in world.names:
        w, s = world.get(name), observed.get(name)
        assert w.role is s.role, name
        assert (w.label.category, w.label.color) == (s.label.category, s.label.color), name


def test_same_geometry(world: Scene, observed: Scene) -> None:
    for name in world.names:
        w, s = world.get(name).geometry, observed.get(name).geometry
        assert w.shape == s.shape, name
        assert len(w.size) == len(s.size), name
        assert all(abs(a - b) <= SIZE_TOL for a, b in zip(w.size, s.size)), (name, w.size, s.size)


def test_positions_match_the_observed_layout(world: Scene, observed: Scene) -> None:
    for name in world.names:
        w, s = world.get(name).position, observed.get(name).position
        assert math.dist(w, s) <= POSE_TOL, (name, w, s)


def test_positions_are_the_scenario_nominals(world: Scene) -> None:
    # Tighter than the observed check: a nominal moved by 1 cm could still pass that one.
    scenario = load_scenario("tabletop")
    assert sorted(o.name for o in scenario.objects) == sorted(world.names)
    for o in scenario.objects:
        assert o.rests_on is None, o.name  # positions are table-plane (x, y); see scenario.py
        w = world.get(o.name)
        assert math.dist(w.position[:2], o.position) <= NOMINAL_TOL, (o.name, w.position, o.position)
        # Resting on the table: the bounding-volume centre sits half a height above it.
        assert w.bottom == pytest.approx(world.platform.table_height, abs=NOMINAL_TOL), o.name


def test_same_platform(world: Scene, observed: Scene) -> None:
    w, s = world.platform, observed.platform
    assert w.workspace_lo == pytest.approx(s.workspace_lo, abs=1e-9)
    assert w.workspace_hi == pytest.approx(s.workspace_hi, abs=1e-9)
    assert w.home == pytest.approx(s.home, abs=1e-9)
    assert w.table_height == pytest.approx(s.table_height, abs=1e-9)
    assert w.dt == pytest.approx(s.dt, abs=1e-12)
    assert w.max_speed == pytest.approx(s.max_speed, abs=1e-9)
    assert w.ee_radius == pytest.approx(s.ee_radius, abs=SIZE_TOL)
    assert w.gripper_max_width == pytest.approx(s.gripper_max_width, abs=SIZE_TOL)
    assert w.base == s.base and w.reach == s.reach
