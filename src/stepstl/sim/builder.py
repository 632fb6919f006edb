"""Scenario -> MuJoCo model: the arm and table asset plus one body per scenario object."""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources

from stepstl.errors import ScenarioError
from stepstl.sim import objects as obj
from stepstl.sim._mujoco import mujoco
from stepstl.sim.scenario import ScenarioConfig

ARM_JOINTS = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")
FINGER_JOINTS = ("finger_left", "finger_right")
_MARKER = "<!-- OBJECTS -->"


def tabletop_xml() -> str:
    """The MJCF text of the arm, gripper, table and cameras (no objects)."""
    return (resources.files("stepstl.sim") / "assets" / "tabletop.xml").read_text()


def scenario_xml(scenario: ScenarioConfig, seed: int | None = None) -> str:
    """The full MJCF of a scenario with objects at the poses drawn from ``seed``."""
    poses = scenario.sample(seed)
    bodies = []
    for o in scenario.objects:
        pos, yaw = poses[o.name]
        bodies.append(obj.object_mjcf(o.name, o.kind, o.size, o.color, pos, yaw, o.fixed))
    base = tabletop_xml()
    if _MARKER not in base:  # pragma: no cover - guards edits of the asset
        raise ScenarioError("tabletop.xml lost its '<!-- OBJECTS -->' marker")
    return base.replace(_MARKER, "\n    ".join(bodies))


@dataclass(frozen=True)
class ModelIndex:
    """Ids into a compiled model, looked up once.

    Attributes:
        arm_qpos: qpos addresses of the six arm joints, shape ``(6,)``.
        arm_dof: dof addresses of the six arm joints, shape ``(6,)``.
        finger_qpos: qpos addresses of the two finger joints.
        tcp_site: id of the ``tcp`` site.
        gripper_actuator: id of the gripper actuator (arm actuators are 0..5).
        object_bodies: ``{object name: body id}``.
        object_qpos: ``{object name: qpos address of its free joint}`` (free bodies only).
        object_dof: ``{object name: dof address of its free joint}`` (free bodies only).
        geom_object: per geom, the index into ``object_names`` or -1, shape ``(ngeom,)``.
        object_names: object names in scenario order.
        arm_geoms: geom ids belonging to the arm and gripper.
    """

    arm_qpos: tuple[int, ...]
    arm_dof: tuple[int, ...]
    finger_qpos: tuple[int, ...]
    tcp_site: int
    gripper_actuator: int
    object_bodies: dict[str, int]
    object_qpos: dict[str, int]
    object_dof: dict[str, int]
    geom_object: tuple[int, ...]
    object_names: tuple[str, ...]
    arm_geoms: frozenset[int]


def index_model(model, scenario: ScenarioConfig) -> ModelIndex:
    """Look up the ids the environment needs in ``model`` (built from ``scenario``)."""
    jid = {n: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n)
           for n in ARM_JOINTS + FINGER_JOINTS}
    names = tuple(o.name for o in scenario.objects)
    bodies = {n: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n) for n in names}
    qpos, dof = {}, {}
    for o in scenario.objects:
        if not o.fixed:
            j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{o.name}/free")
            qpos[o.name] = int(model.jnt_qposadr[j])
            dof[o.name] = int(model.jnt_dofadr[j])
    body_to_obj = {b: i for i, b in enumerate(bodies[n] for n in names)}
    geom_object = tuple(body_to_obj.get(int(model.geom_bodyid[g]), -1) for g in range(model.ngeom))
    base = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "base")
    arm_bodies = set()
    for b in range(model.nbody):
        a = b
        while a > 0:
            if a == base:
                arm_bodies.add(b)
                break
            a = int(model.body_parentid[a])
    arm_geoms = frozenset(g for g in range(model.ngeom) if int(model.geom_bodyid[g]) in arm_bodies)
    return ModelIndex(
        arm_qpos=tuple(int(model.jnt_qposadr[jid[n]]) for n in ARM_JOINTS),
        arm_dof=tuple(int(model.jnt_dofadr[jid[n]]) for n in ARM_JOINTS),
        finger_qpos=tuple(int(model.jnt_qposadr[jid[n]]) for n in FINGER_JOINTS),
        tcp_site=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tcp"),
        gripper_actuator=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, "gripper"),
        object_bodies=bodies, object_qpos=qpos, object_dof=dof,
        geom_object=geom_object, object_names=names, arm_geoms=arm_geoms,
    )


def build_model(scenario: ScenarioConfig, seed: int | None = None):
    """Compile the scenario into a ``mujoco.MjModel`` (objects at the poses drawn from ``seed``).

    Raises:
        ScenarioError: MuJoCo rejected the generated MJCF (the message says why).
    """
    xml = scenario_xml(scenario, seed)
    try:
        return mujoco.MjModel.from_xml_string(xml)
    except ValueError as exc:
        raise ScenarioError(f"MuJoCo could not compile scenario {scenario.name!r}: {exc}") from None
