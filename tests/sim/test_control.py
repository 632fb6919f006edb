"""Damped-least-squares IK and the speed-limited Cartesian reference."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stepstl.errors import SimError
from stepstl.sim.builder import build_model, index_model
from stepstl.sim.control import CartesianController, ControllerConfig, tcp_yaw, yaw_matrix


@pytest.fixture(scope="module")
def controller(one_cube):
    m = build_model(one_cube)
    return CartesianController(m, index_model(m, one_cube))


@pytest.mark.parametrize("pos", [(0.0, 0.17, 0.28), (0.0, 0.32, 0.02), (-0.25, 0.25, 0.05),
                                 (0.25, 0.40, 0.02), (0.1, 0.45, 0.15)])
@pytest.mark.parametrize("yaw", [0.0, 1.2, -2.5])
def test_ik_reaches_tool_down_poses(controller, pos, yaw):
    q = controller.reset(np.array(pos), yaw)
    p, r = controller.forward(q)
    np.testing.assert_allclose(p, pos, atol=1e-4)
    np.testing.assert_allclose(r[:, 2], (0.0, 0.0, 1.0), atol=1e-3)  # tool axis vertical
    assert abs(math.remainder(tcp_yaw(r) - yaw, 2 * math.pi)) < 1e-3


def test_out_of_reach_home_is_an_error(controller):
    with pytest.raises(SimError, match="out of the arm's reach"):
        controller.reset(np.array([0.6, 0.6, 0.3]), 0.0)


def test_reference_respects_the_speed_limits(controller):
    controller.reset(np.array([0.0, 0.3, 0.1]), 0.0)
    cfg = controller.config
    prev, prev_yaw = controller.ref_pos.copy(), controller.ref_yaw
    for _ in range(10):
        controller.track(np.array([0.2, 0.4, 0.2]), 2.0, 0.02)
        assert np.linalg.norm(controller.ref_pos - prev) <= cfg.max_speed * 0.02 + 1e-12
        assert abs(controller.ref_yaw - prev_yaw) <= cfg.max_yaw_rate * 0.02 + 1e-12
        prev, prev_yaw = controller.ref_pos.copy(), controller.ref_yaw
    p, _ = controller.forward(controller.q_target)
    np.testing.assert_allclose(p, controller.ref_pos, atol=1e-3)  # IK keeps up


def test_yaw_turns_the_short_way_round(controller):
    controller.reset(np.array([0.0, 0.3, 0.1]), 3.0)
    controller.track(controller.ref_pos, -3.0, 0.02)  # -3.0 is 0.28 rad away through +pi
    assert controller.ref_yaw > 3.0


def test_yaw_matrix_is_a_rotation():
    r = yaw_matrix(0.7)
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
    assert tcp_yaw(r) == pytest.approx(0.7)
    assert ControllerConfig().max_speed > 0


def test_the_platform_reach_table_matches_the_arm(controller):
    """ARM_REACH (the platform's tool-down reach, used by validation and repair) is what the IK
    reaches: a point 5 mm inside the radius is reachable, one 2 cm outside is not."""
    from stepstl.sim.control import HOME_GUESS
    from stepstl.sim.env import ARM_REACH

    def reachable(x: float, y: float, z: float, pan: float) -> bool:
        guesses = (HOME_GUESS + np.array([pan, 0, 0, 0, 0, 0]), HOME_GUESS)
        return any(controller.solve(np.array([x, y, z]), 0.0, q, iterations=300, tol=1e-7)[1]
                   < 1e-3 for q in guesses)

    for z, radius in ARM_REACH[::2]:
        for deg in (-50.0, 0.0, 50.0):  # the robot's front, where the workspace is
            a = math.radians(deg)
            inside, outside = radius - 0.005, radius + 0.02
            assert reachable(-inside * math.sin(a), inside * math.cos(a), z, a), (z, deg)
            assert not reachable(-outside * math.sin(a), outside * math.cos(a), z, a), (z, deg)
