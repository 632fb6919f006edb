"""The compiled MuJoCo model: UR3e dimensions, physics options, cameras, collision classes."""

from __future__ import annotations

import numpy as np
import pytest

from stepstl.sim._mujoco import mujoco
from stepstl.sim.builder import ARM_JOINTS, build_model, index_model
from stepstl.sim.scenario import builtin_scenarios, load_scenario


@pytest.fixture(scope="module")
def model(one_cube):
    return build_model(one_cube)


def _body(model, name):
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)


def test_link_offsets_are_the_ur3e_lengths(model):
    # d1, a2, a3, d4, d5, d6 of the UR3e, each as the offset between consecutive joint bodies.
    offsets = {
        "upper_arm_link": (0.0, 0.0, 0.152),
        "forearm_link": (0.0, 0.244, 0.0),
        "wrist_1_link": (0.0, 0.213, 0.0),
        "wrist_2_link": (0.131, 0.0, 0.0),
        "wrist_3_link": (0.0, 0.085, 0.0),
        "gripper": (0.0, 0.0, -0.092),
    }
    for name, off in offsets.items():
        np.testing.assert_allclose(model.body_pos[_body(model, name)], off, atol=1e-12)


def test_physics_options_give_stable_friction_grasps(model):
    assert model.opt.timestep == pytest.approx(0.002)
    assert int(model.opt.integrator) == int(mujoco.mjtIntegrator.mjINT_IMPLICITFAST)
    assert int(model.opt.cone) == int(mujoco.mjtCone.mjCONE_ELLIPTIC)
    assert model.opt.impratio >= 5


def test_arm_bodies_are_gravity_compensated_and_servoed(model):
    for name in ("shoulder_link", "upper_arm_link", "forearm_link", "wrist_1_link",
                 "wrist_2_link", "wrist_3_link", "gripper", "finger_left", "finger_right"):
        assert model.body_gravcomp[_body(model, name)] == 1.0
    for i, joint in enumerate(ARM_JOINTS):
        assert mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, i) == joint
        assert int(model.actuator_gaintype[i]) == int(mujoco.mjtGain.mjGAIN_FIXED)
        assert model.actuator_forcelimited[i]
    g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, "gripper")
    assert model.actuator_forcerange[g, 1] <= 20.0  # force-limited jaws


def test_cameras_and_tcp_exist(model):
    for cam in ("front", "top", "wrist"):
        assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, cam) >= 0
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tcp") >= 0


def test_fingers_are_coupled_and_pads_grip_hard(model):
    eq = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, "finger_coupling")
    assert int(model.eq_type[eq]) == int(mujoco.mjtEq.mjEQ_JOINT)
    pad = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "finger_left_pad")
    assert model.geom_friction[pad, 0] >= 1.5


def test_arm_geoms_skip_each_other_but_hit_objects(model, one_cube):
    ix = index_model(model, one_cube)
    cube = [g for g, o in enumerate(ix.geom_object) if o == 0]
    for a in ix.arm_geoms:
        for b in ix.arm_geoms:
            assert not (model.geom_contype[a] & model.geom_conaffinity[b])
    arm = sorted(ix.arm_geoms)[3]
    assert (model.geom_contype[arm] & model.geom_conaffinity[cube[0]]) or \
        (model.geom_contype[cube[0]] & model.geom_conaffinity[arm])


@pytest.mark.parametrize("name", builtin_scenarios())
def test_every_builtin_scenario_compiles_and_indexes(name):
    sc = load_scenario(name)
    m = build_model(sc)
    ix = index_model(m, sc)
    assert set(ix.object_bodies) == {o.name for o in sc.objects}
    assert set(ix.object_qpos) == {o.name for o in sc.objects if not o.fixed}
    assert all(o in ix.geom_object for o in range(len(sc.objects)))
