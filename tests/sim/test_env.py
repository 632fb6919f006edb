"""The Gymnasium environment: determinism, control, observations, images, Scene."""

from __future__ import annotations

import numpy as np
import pytest

from stepstl.errors import SimError
from stepstl.sim.env import GRIPPER_OPEN, EnvConfig, TabletopEnv, make_env
from stepstl.sim.render import SEG_BACKGROUND, SEG_ROBOT
from stepstl.world import Role, Scene


@pytest.fixture(scope="module")
def env(one_cube):
    e = make_env(one_cube)
    yield e
    e.close()


def _rollout(env, seed, actions):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for a in actions:
        out.append(env.step(a)[0])
    return out


def test_same_seed_same_episode(one_cube, env):
    actions = [np.array([0.05, 0.3, 0.1 - 0.002 * i, 0.3, 0.02]) for i in range(15)]
    a = _rollout(env, 3, actions)
    other = make_env(one_cube)
    b = _rollout(other, 3, actions)
    for oa, ob in zip(a, b):
        for k in oa:
            np.testing.assert_array_equal(oa[k], ob[k], err_msg=k)
    c = _rollout(env, 4, actions[:1])
    assert not np.array_equal(c[0]["object_pos"], a[0]["object_pos"])


def test_observation_fits_its_space(env):
    obs, info = env.reset(seed=0)
    assert info["layout_seed"] == 0
    assert set(obs) == set(env.observation_space.spaces)
    for k, space in env.observation_space.spaces.items():
        assert obs[k].shape == space.shape, k
    assert obs["gripper_width"][0] == pytest.approx(GRIPPER_OPEN, abs=1e-3)
    assert obs["time"][0] == 0.0
    np.testing.assert_allclose(obs["ee_pos"], env.config.home_pos, atol=2e-3)


def test_position_control_reaches_the_target(env):
    env.reset(seed=0)
    target = np.array([0.1, 0.35, 0.12])
    for _ in range(75):
        obs, *_ = env.step(np.array([*target, 0.8, GRIPPER_OPEN]))
    np.testing.assert_allclose(obs["ee_pos"], target, atol=3e-3)
    assert obs["ee_yaw"][0] == pytest.approx(0.8, abs=0.02)
    assert np.linalg.norm(obs["ee_vel"]) < 0.02
    assert obs["time"][0] == pytest.approx(1.5)


def test_targets_are_clipped_to_the_workspace(env):
    env.reset(seed=0)
    for _ in range(60):
        obs, *_ = env.step(np.array([0.0, 0.3, -0.5, 0.0, GRIPPER_OPEN]))
    assert obs["ee_pos"][2] >= env.scenario.workspace_lo[2] - 3e-3


def test_velocity_control_obeys_the_speed_limit(one_cube):
    e = make_env(one_cube, control="velocity")
    obs, _ = e.reset(seed=0)
    start = obs["ee_pos"].copy()
    peak = 0.0
    for _ in range(25):
        obs, *_ = e.step(np.array([5.0, 5.0, 0.0, 0.0, GRIPPER_OPEN]))
        peak = max(peak, float(np.linalg.norm(obs["ee_vel"])))
    limit = e.config.controller.max_speed
    moved = np.linalg.norm(obs["ee_pos"] - start)
    assert 0.6 * limit * 0.5 < moved <= limit * 0.5 + 0.005
    assert peak <= 1.15 * limit
    d = obs["ee_pos"] - start
    assert d[0] == pytest.approx(d[1], abs=0.01)  # moved along the commanded direction


def test_gripper_closes_and_opens(env):
    env.reset(seed=0)
    for _ in range(20):
        obs, *_ = env.step(np.array([*env.controller.ref_pos, 0.0, 0.0]))
    assert obs["gripper_width"][0] < 0.003
    for _ in range(20):
        obs, *_ = env.step(np.array([*env.controller.ref_pos, 0.0, 0.05]))
    assert obs["gripper_width"][0] == pytest.approx(0.05, abs=0.003)


@pytest.mark.parametrize(("action", "pattern"), [
    (np.zeros(4), r"action must be 5 finite numbers.*shape \(4,\)"),
    (np.array([0, 0.3, 0.1, np.nan, 0.0]), "action must be 5 finite numbers"),
])
def test_bad_actions_are_rejected(env, action, pattern):
    env.reset(seed=0)
    with pytest.raises(SimError, match=pattern):
        env.step(action)


@pytest.mark.parametrize(("kwargs", "pattern"), [
    ({"control": "torque"}, r"control must be one of 'position', 'velocity'"),
    ({"dt": 0.015}, "multiple of the 0.002 s physics step"),
    ({"cameras": ("side",)}, r"unknown camera\(s\) \['side'\]"),
])
def test_bad_configs_are_rejected(kwargs, pattern):
    with pytest.raises(SimError, match=pattern):
        EnvConfig(**kwargs)


def test_a_home_outside_the_workspace_is_rejected(one_cube):
    with pytest.raises(SimError, match=r"home_pos \[0.0, 0.17, 0.5\] lies outside the workspace"):
        make_env(one_cube, home_pos=(0.0, 0.17, 0.5))


def test_unknown_config_keys_are_rejected():
    with pytest.raises(SimError, match=r"unknown EnvConfig key\(s\) \['camera'\]"):
        EnvConfig.from_dict({"camera": "top"})
    with pytest.raises(SimError, match=r"unknown controller key\(s\) \['speed'\]"):
        EnvConfig.from_dict({"controller": {"speed": 1.0}})


def test_images_depth_and_segmentation(one_cube):
    e = TabletopEnv(EnvConfig(cameras=("front", "wrist"), image_size=(64, 48), depth=True,
                              segmentation=True), scenario=one_cube)
    obs, _ = e.reset(seed=0)
    assert obs["rgb_front"].shape == (48, 64, 3) and obs["rgb_front"].dtype == np.uint8
    assert obs["depth_front"].shape == (48, 64)
    depth = obs["depth_front"]
    seen = np.isfinite(depth)
    assert 0.2 < float(depth[seen].min()) < float(depth[seen].max()) < 3.0
    assert not seen[0, 0] and not seen[0, -1] and seen[-1].all()  # sky at the top corners
    seg = obs["seg_front"]
    assert {0, 1} <= set(np.unique(seg).tolist())  # the cube and the plate are visible
    assert SEG_ROBOT in seg and SEG_BACKGROUND in seg
    assert obs["rgb_wrist"].std() > 5  # not a blank frame
    e.close()


def test_contacts_report_touching_and_grasping(env):
    obs, _ = env.reset(seed=0)
    assert obs["contact_robot"].tolist() == [0, 0] and obs["grasped"].tolist() == [0, 0]


def test_observe_reports_live_poses_roles_and_platform(env):
    env.reset(seed=2)
    scene = env.observe()
    assert isinstance(scene, Scene)
    assert scene.names == ("red_cube", "plate")
    cube = scene.get("red_cube")
    assert cube.role is Role.MANIPULATED and cube.label.category == "cube"
    assert cube.label.color == "red"
    assert cube.geometry.shape == "box" and cube.geometry.size == (0.02, 0.02, 0.02)
    pos, _ = env.object_pose("red_cube")
    np.testing.assert_allclose(cube.pose.position, pos)
    assert cube.bottom == pytest.approx(0.0, abs=1e-3)  # resting on the table top
    assert scene.get("plate").role is Role.SUPPORT
    p = scene.platform
    assert p.table_height == 0.0 and p.dt == pytest.approx(0.02)
    assert p.contains(tuple(env.tcp_pose()[0]), tol=1e-3)
    state = env.robot_state()
    assert state.held is None and state.ee_position.shape == (3,)
    with pytest.raises(SimError, match="no object 'blue_cube'.*'red_cube'"):
        env.object_pose("blue_cube")


def test_reset_options_are_checked(env):
    _, info = env.reset(seed=1, options={"layout_seed": 9})
    assert info["layout_seed"] == 9
    with pytest.raises(SimError, match=r"unknown reset option\(s\) \['layout'\]"):
        env.reset(options={"layout": 1})


def test_gymnasium_env_checker_passes(one_cube):
    import warnings

    from gymnasium.utils.env_checker import check_env

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # generic advice on unbounded Boxes
        check_env(make_env(one_cube), skip_render_check=True)


def test_render_mode_returns_the_front_camera(one_cube):
    e = TabletopEnv(EnvConfig(image_size=(32, 24)), scenario=one_cube, render_mode="rgb_array")
    e.reset(seed=0)
    assert e.render().shape == (24, 32, 3)
    with pytest.raises(SimError, match="render_mode must be None or 'rgb_array'"):
        TabletopEnv(scenario=one_cube, render_mode="human")


def test_operational_space_control_tracks_and_grasps(one_cube):
    from stepstl.sim.scripted import run_task

    e = make_env(one_cube, controller={"mode": "osc"})
    e.reset(seed=0)
    gains = e.model.actuator_gainprm[:6, 0].tolist()
    assert gains == [1.0] * 6 and not e.model.actuator_biasprm[:6].any()  # torque motors
    target = np.array([0.1, 0.35, 0.12])
    for _ in range(75):
        obs, *_ = e.step(np.array([*target, 0.8, GRIPPER_OPEN]))
    np.testing.assert_allclose(obs["ee_pos"], target, atol=3e-3)
    assert obs["ee_yaw"][0] == pytest.approx(0.8, abs=0.02)
    e.reset(seed=1)
    assert run_task("pick_place", e).ok


@pytest.mark.parametrize(("kwargs", "pattern"), [
    ({"mode": "torque"}, "mode must be 'ik' or 'osc'"),
    ({"max_speed": 0.0}, "max_speed must be a positive number"),
    ({"iterations": 0}, "iterations must be an integer >= 1"),
])
def test_bad_controller_configs_are_rejected(kwargs, pattern):
    from stepstl.sim.control import ControllerConfig

    with pytest.raises(SimError, match=pattern):
        ControllerConfig(**kwargs)
