"""Gymnasium registration and ``make_env(render_mode=...)``, as docs/sim.md documents them."""

from __future__ import annotations

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from stepstl.errors import SimError
from stepstl.sim import builtin_scenarios, env_id, make_env, register_envs


def test_make_env_takes_a_render_mode():
    env = make_env("pick_place", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (128, 128, 3) and frame.dtype == np.uint8 and frame.any()
    env.close()
    assert make_env("pick_place").render() is None
    with pytest.raises(SimError, match="render_mode must be None or 'rgb_array'"):
        make_env("pick_place", render_mode="human")


@pytest.mark.parametrize("scenario", builtin_scenarios())
def test_every_scenario_has_a_gymnasium_id(scenario):
    assert env_id(scenario) in register_envs()
    env = gym.make(env_id(scenario), control="velocity")
    obs, info = env.reset(seed=3)
    assert env.unwrapped.scenario.name == scenario and info["layout_seed"] == 3
    assert env.observation_space.contains(obs)
    obs, *_ = env.step(env.action_space.sample())
    assert env.observation_space.contains(obs)
    env.close()


def test_the_tabletop_id_makes_the_full_tabletop_with_rendering():
    env = gym.make("stepstl/Tabletop-v0", render_mode="rgb_array")
    env.reset(seed=0)
    assert len(env.unwrapped.index.object_names) == 9
    assert env.render().shape == (128, 128, 3)
    env.close()
