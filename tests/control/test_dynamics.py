"""Dynamics models: closed-form rollouts against step-by-step ones, bounds, bad configs."""

import dataclasses

import numpy as np
import pytest
import torch

from stepstl.control import (
    DoubleIntegrator,
    EndEffectorConfig,
    EndEffectorKinematics,
    LinearDynamics,
    Unicycle,
)
from stepstl.errors import ControlError, StepError


def _stepwise(model, x0, actions):
    x = x0.expand(actions.shape[0], -1)
    out = [x]
    for k in range(actions.shape[1]):
        x = model.step(x, actions[:, k])
        out.append(x)
    return torch.stack(out, dim=1)


@pytest.mark.parametrize("model", [
    DoubleIntegrator(2), DoubleIntegrator(3),
    EndEffectorKinematics(), EndEffectorKinematics(EndEffectorConfig(accel_limit=2.0)),
    Unicycle(0.1),
], ids=["di2", "di3", "ee-vel", "ee-acc", "unicycle"])
def test_rollout_matches_stepping(model):
    g = torch.Generator().manual_seed(0)
    B, H = 4, 7
    x0 = torch.randn(model.state_dim, generator=g, dtype=torch.float64)
    low = torch.as_tensor(model.action_low)
    high = torch.as_tensor(model.action_high)
    a = low + (high - low) * torch.rand((B, H, model.action_dim), generator=g, dtype=torch.float64)
    got = model.rollout(x0, a)
    assert got.shape == (B, H + 1, model.state_dim)
    torch.testing.assert_close(got, _stepwise(model, x0, a))
    torch.testing.assert_close(got[:, 0], x0.expand(B, -1))


def test_double_integrator_is_stlpys():
    m = DoubleIntegrator(2)
    x = torch.tensor([[1.0, 2.0, 0.5, -0.5]], dtype=torch.float64)
    u = torch.tensor([[0.25, 0.5]], dtype=torch.float64)
    torch.testing.assert_close(m.step(x, u), torch.tensor([[1.5, 1.5, 0.75, 0.0]], dtype=torch.float64))
    assert m.action_low.tolist() == [-0.5, -0.5]
    assert m.state_low.tolist() == [0.0, 0.0, -1.0, -1.0]
    assert m.state_high.tolist() == [10.0, 10.0, 1.0, 1.0]


def test_end_effector_velocity_model_moves_by_dt_times_command():
    m = EndEffectorKinematics(EndEffectorConfig(dt=0.02, v_max=0.5))
    a = torch.full((1, 3, 3), 0.5, dtype=torch.float64)
    x = m.rollout(torch.zeros(3, dtype=torch.float64), a)
    torch.testing.assert_close(x[0, -1], torch.full((3,), 0.03, dtype=torch.float64))
    assert m.action_high.tolist() == [0.5, 0.5, 0.5]
    v = m.velocities(x, a)
    assert v.shape == x.shape and float(v[0, -1].abs().sum()) == 0.0


def test_robot_state_carries_the_held_object_with_the_end_effector():
    m = EndEffectorKinematics()
    x = torch.zeros((2, 5, 3), dtype=torch.float64)
    a = torch.zeros((2, 4, 3), dtype=torch.float64)
    rs = m.robot_state(x, a, held="cube")
    assert rs.held == "cube" and rs.shape == (2, 5)


@pytest.mark.parametrize("make, match", [
    (lambda: EndEffectorConfig(dt=0.0), "dt must be a positive"),
    (lambda: EndEffectorConfig(v_max=-1), "v_max must be a positive"),
    (lambda: EndEffectorConfig(accel_limit=0), "accel_limit must be None"),
    (lambda: EndEffectorConfig(workspace_low=(0, 0, 1), workspace_high=(1, 1, 0)), "low < high"),
    (lambda: LinearDynamics(np.eye(2), np.ones((3, 1)), action_low=-1, action_high=1), "same n"),
    (lambda: LinearDynamics(np.eye(2), np.ones((2, 1)), action_low=1, action_high=-1), "unordered"),
    (lambda: LinearDynamics(np.eye(2), np.ones((2, 1)), action_low=-np.inf, action_high=1), "finite"),
    (lambda: DoubleIntegrator(0), "positive integer"),
    (lambda: Unicycle(dt=-0.1), "positive number"),
])
def test_bad_configs_raise_one_clear_error(make, match):
    with pytest.raises(ControlError, match=match) as info:
        make()
    assert isinstance(info.value, StepError) and isinstance(info.value, ValueError)


def test_rollout_rejects_wrong_action_shape():
    with pytest.raises(ControlError, match=r"actions must have shape \(B, H, 2\)"):
        DoubleIntegrator(2).rollout(torch.zeros(4), torch.zeros((1, 3, 3)))


def test_config_is_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        EndEffectorConfig().dt = 0.1  # type: ignore[misc]
