"""The MuJoCo tabletop simulation: the only stepstl package that imports ``mujoco``.

Importing ``stepstl.sim`` is cheap; the submodules (and mujoco) load on first use of a name:

- :class:`TabletopEnv`, :class:`EnvConfig`, :func:`make_env` - the Gymnasium environment
  (``stepstl.sim.env``), with ``observe() -> stepstl.world.Scene`` and ``perceive()``;
  :func:`register_envs` registers ``gymnasium.make("stepstl/Tabletop-v0")`` and one id per
  scenario (done when ``stepstl.sim.env`` is imported);
- :class:`ScenarioConfig`, :func:`load_scenario`, :func:`builtin_scenarios` - scenarios as
  YAML data (``stepstl.sim.scenario``, no mujoco);
- :class:`CartesianController`, :class:`ControllerConfig` - DLS IK onto joint servos;
- :class:`ScriptedSkills`, :class:`SkillConfig` - scripted pick, place and stack;
- :class:`DemoRecorder`, :class:`VideoRecorder`, :func:`load_demo` - demonstrations, videos.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "TabletopEnv": "stepstl.sim.env", "EnvConfig": "stepstl.sim.env",
    "make_env": "stepstl.sim.env", "GRIPPER_OPEN": "stepstl.sim.env",
    "register_envs": "stepstl.sim.env", "env_id": "stepstl.sim.env",
    "ScenarioConfig": "stepstl.sim.scenario", "ObjectSpec": "stepstl.sim.scenario",
    "load_scenario": "stepstl.sim.scenario", "builtin_scenarios": "stepstl.sim.scenario",
    "scenario_from_dict": "stepstl.sim.scenario",
    "CartesianController": "stepstl.sim.control", "ControllerConfig": "stepstl.sim.control",
    "ScriptedSkills": "stepstl.sim.scripted", "SkillConfig": "stepstl.sim.scripted",
    "SkillResult": "stepstl.sim.scripted", "Outcome": "stepstl.sim.scripted",
    "stack_intact": "stepstl.sim.scripted",
    "DemoRecorder": "stepstl.sim.recorder", "VideoRecorder": "stepstl.sim.recorder",
    "Demo": "stepstl.sim.recorder", "load_demo": "stepstl.sim.recorder",
    "save_demo": "stepstl.sim.recorder",
    "CameraRenderer": "stepstl.sim.render",
}

__all__ = [  # noqa: RUF022 - same order as _EXPORTS
    "TabletopEnv",
    "EnvConfig",
    "make_env",
    "GRIPPER_OPEN",
    "register_envs",
    "env_id",
    "ScenarioConfig",
    "ObjectSpec",
    "load_scenario",
    "builtin_scenarios",
    "scenario_from_dict",
    "CartesianController",
    "ControllerConfig",
    "ScriptedSkills",
    "SkillConfig",
    "SkillResult",
    "Outcome",
    "stack_intact",
    "DemoRecorder",
    "VideoRecorder",
    "Demo",
    "load_demo",
    "save_demo",
    "CameraRenderer",
]


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'stepstl.sim' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)
