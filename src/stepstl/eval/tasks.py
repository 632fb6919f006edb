"""Evaluation tasks as data: one YAML file per task under ``stepstl/eval/tasks/``.

A task names its experiment (``rq1``, ``rq3``, ``suite``), its constraint group, the
instruction, the simulator scenario, the per-trial randomization (the scenario's own pose noise,
widened per object by ``randomize``; a trial's seed draws the layout), a time budget on the sim
clock, and ground-truth checks that :mod:`stepstl.eval.oracle` evaluates on the simulator's
state::

    id: spatial_left_of_mug
    experiment: rq1
    group: spatial
    instruction: "put the red cube 8 cm left of the pink mug"
    scenario: tabletop
    time_budget: 40            # seconds of sim time for the whole episode, recalls included
    max_recalls: 3
    recall_threshold: 0.0      # m; < 0: the monitor tolerates that much violation (RQ3's tight margin)
    randomize: {red_cube: {x: 0.03, y: 0.02, yaw: 0.6}}
    start: {x: 0.03, y: 0.02, z: 0.02}   # the arm's start pose, drawn around its home
    checks:
      - {name: placed, kind: at, object: red_cube, relative_to: pink_mug, offset: [-0.08, 0], tolerance: 0.025}
      - {kind: unmoved, objects: [green_cube, blue_cube], tolerance: 0.02}
      - {kind: keep_out, around: stove, radius: 0.05, height: 0.25}
      - {kind: window, check: placed, start: 5, end: 8}
      - {kind: order, checks: [first, second]}

Check kinds (all lengths in metres, times in seconds of sim time since reset):

- ``at``: at the end of the episode (after the world settled) ``object`` lies within
  ``tolerance`` of the final position of ``relative_to`` plus ``offset`` (2 values: in the
  table plane; 3 values: also in height); without ``relative_to`` the offset is absolute
  ``(x, y[, z])``. This is a *goal*: the task is done when every ``at`` check holds.
- ``unmoved``: each listed object stays within ``tolerance`` of where it started, at every step.
- ``keep_out``: the gripper's tool point, and any object while the fingers grasp it, never
  enter the vertical cylinder of ``radius`` around the start position of ``around`` (up to
  ``height`` above the table), at every step.
- ``window``: the first time the named ``at`` check held with the object released lies in
  ``[start, end]``.
- ``order``: the named ``at`` checks first held in the given order.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

from stepstl.errors import EvalTaskError

EXPERIMENTS = ("rq1", "rq3", "suite")
GROUPS = ("logical", "spatial", "logical+spatial", "temporal", "stacking", "suite")
CHECK_KINDS = ("at", "unmoved", "keep_out", "window", "order")

_TASK_KEYS = {"id", "experiment", "group", "instruction", "scenario", "time_budget",
              "max_recalls", "randomize", "checks", "description", "recall_threshold", "start"}
_CHECK_KEYS = {
    "at": ({"kind", "object"}, {"name", "relative_to", "offset", "tolerance"}),
    "unmoved": ({"kind", "objects"}, {"name", "tolerance"}),
    "keep_out": ({"kind", "around", "radius"}, {"name", "height"}),
    "window": ({"kind", "check", "start", "end"}, {"name"}),
    "order": ({"kind", "checks"}, {"name"}),
}


@dataclass(frozen=True)
class Check:
    """One ground-truth check; the fields a kind does not use keep their defaults."""

    name: str
    kind: str
    object: str | None = None
    objects: tuple[str, ...] = ()
    relative_to: str | None = None
    offset: tuple[float, ...] = (0.0, 0.0)
    tolerance: float = 0.02
    around: str | None = None
    radius: float = 0.0
    height: float = 0.25
    check: str | None = None
    checks: tuple[str, ...] = ()
    start: float = 0.0
    end: float = 0.0


@dataclass(frozen=True)
class Task:
    """One evaluation task (see the module docstring)."""

    id: str
    experiment: str
    group: str
    instruction: str
    scenario: str
    time_budget: float
    max_recalls: int
    checks: tuple[Check, ...]
    randomize: dict[str, dict[str, float]] = field(default_factory=dict)
    description: str = ""
    recall_threshold: float = 0.0
    #: start-pose noise: the tool point's home is drawn uniformly within +-{x, y, z} m of the
    #: environment's home, by the trial seed
    start: dict[str, float] = field(default_factory=dict)

    def scenario_config(self) -> Any:
        """The scenario with this task's widened pose noise (a :class:`ScenarioConfig`)."""
        from stepstl.sim.scenario import Randomization, load_scenario

        sc = load_scenario(self.scenario)
        objects = []
        for o in sc.objects:
            extra = self.randomize.get(o.name)
            if extra is not None:
                o = replace(o, randomize=Randomization(**extra))
            objects.append(o)
        return replace(sc, objects=tuple(objects))


def _fail(where: str, message: str) -> None:
    raise EvalTaskError(f"{where}: {message}")


def _num(value: Any, where: str, *, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        _fail(where, f"expected a number, got {value!r}")
    if positive and value <= 0:
        _fail(where, f"expected a number > 0, got {value!r}")
    return float(value)


def _parse_check(raw: Any, i: int, where: str) -> Check:
    at = f"{where}: checks[{i}]"
    if not isinstance(raw, dict):
        _fail(at, f"expected a mapping with a 'kind', got {raw!r}")
    kind = raw.get("kind")
    if kind not in CHECK_KINDS:
        _fail(at, f"unknown check kind {kind!r}; expected one of {', '.join(CHECK_KINDS)}")
    required, optional = _CHECK_KEYS[kind]
    missing = sorted(required - raw.keys())
    if missing:
        _fail(at, f"the {kind!r} check needs {', '.join(missing)}; add them")
    unknown = sorted(raw.keys() - required - optional)
    if unknown:
        _fail(at, f"unknown key(s) {', '.join(unknown)} for the {kind!r} check; allowed: "
                  f"{', '.join(sorted(required | optional))}")
    args: dict[str, Any] = {"name": str(raw.get("name", f"{kind}{i}")), "kind": kind}
    if kind == "at":
        args["object"] = str(raw["object"])
        if raw.get("relative_to") is not None:
            args["relative_to"] = str(raw["relative_to"])
        off = raw.get("offset", [0.0, 0.0])
        if not isinstance(off, list) or len(off) not in (2, 3):
            _fail(f"{at}.offset", f"expected 2 or 3 numbers, got {off!r}")
        args["offset"] = tuple(_num(v, f"{at}.offset") for v in off)
        args["tolerance"] = _num(raw.get("tolerance", 0.02), f"{at}.tolerance", positive=True)
    elif kind == "unmoved":
        objs = raw["objects"]
        if not isinstance(objs, list) or not objs:
            _fail(f"{at}.objects", f"expected a non-empty list of object names, got {objs!r}")
        args["objects"] = tuple(str(o) for o in objs)
        args["tolerance"] = _num(raw.get("tolerance", 0.02), f"{at}.tolerance", positive=True)
    elif kind == "keep_out":
        args["around"] = str(raw["around"])
        args["radius"] = _num(raw["radius"], f"{at}.radius", positive=True)
        args["height"] = _num(raw.get("height", 0.25), f"{at}.height", positive=True)
    elif kind == "window":
        args["check"] = str(raw["check"])
        args["start"] = _num(raw["start"], f"{at}.start")
        args["end"] = _num(raw["end"], f"{at}.end")
        if args["end"] < args["start"]:
            _fail(at, f"window end {args['end']} is before its start {args['start']}; swap them")
    elif kind == "order":
        names = raw["checks"]
        if not isinstance(names, list) or len(names) < 2:
            _fail(f"{at}.checks", f"expected a list of at least 2 check names, got {names!r}")
        args["checks"] = tuple(str(n) for n in names)
    return Check(**args)


def task_from_dict(data: Any, *, source: str = "<dict>") -> Task:
    """Validate a task mapping and return the :class:`Task`.

    Raises:
        EvalTaskError: a key is missing or unknown, a value has the wrong type, a check refers
            to an unknown check or to an object the scenario lacks.
    """
    if not isinstance(data, dict):
        _fail(source, f"expected a mapping of task fields, got {type(data).__name__}")
    missing = sorted({"id", "experiment", "group", "instruction", "scenario", "checks"}
                     - data.keys())
    if missing:
        _fail(source, f"missing key(s) {', '.join(missing)}; every task needs id, experiment, "
                      "group, instruction, scenario and checks")
    unknown = sorted(data.keys() - _TASK_KEYS)
    if unknown:
        _fail(source, f"unknown key(s) {', '.join(unknown)}; allowed: {', '.join(sorted(_TASK_KEYS))}")
    if data["experiment"] not in EXPERIMENTS:
        _fail(f"{source}: experiment", f"expected one of {', '.join(EXPERIMENTS)}, got "
                                       f"{data['experiment']!r}")
    if data["group"] not in GROUPS:
        _fail(f"{source}: group", f"expected one of {', '.join(GROUPS)}, got {data['group']!r}")
    raw_checks = data["checks"]
    if not isinstance(raw_checks, list) or not raw_checks:
        _fail(f"{source}: checks", "expected a non-empty list of checks")
    checks = tuple(_parse_check(c, i, source) for i, c in enumerate(raw_checks))
    names = [c.name for c in checks]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        _fail(f"{source}: checks", f"check name(s) {', '.join(dup)} used twice; names must be unique")
    goals = {c.name for c in checks if c.kind == "at"}
    if not goals:
        _fail(f"{source}: checks", "no 'at' check: a task needs at least one goal to be done")
    for c in checks:
        refs = (c.check,) if c.kind == "window" else c.checks if c.kind == "order" else ()
        for r in refs:
            if r not in goals:
                _fail(f"{source}: check {c.name!r}", f"refers to {r!r}, which is not an 'at' "
                                                     f"check; 'at' checks: {', '.join(sorted(goals))}")
    randomize = data.get("randomize") or {}
    if not isinstance(randomize, dict):
        _fail(f"{source}: randomize", f"expected {{object: {{x, y, yaw}}}}, got {randomize!r}")
    clean: dict[str, dict[str, float]] = {}
    for obj, noise in randomize.items():
        if not isinstance(noise, dict) or not noise.keys() <= {"x", "y", "yaw"}:
            _fail(f"{source}: randomize.{obj}", f"expected a mapping of x, y, yaw, got {noise!r}")
        clean[str(obj)] = {k: _num(v, f"{source}: randomize.{obj}.{k}") for k, v in noise.items()}
    budget = _num(data.get("time_budget", 60.0), f"{source}: time_budget", positive=True)
    recalls = data.get("max_recalls", 3)
    if isinstance(recalls, bool) or not isinstance(recalls, int) or recalls < 0:
        _fail(f"{source}: max_recalls", f"expected an integer >= 0, got {recalls!r}")
    threshold = _num(data.get("recall_threshold", 0.0), f"{source}: recall_threshold")
    start = data.get("start") or {}
    if not isinstance(start, dict) or not start.keys() <= {"x", "y", "z"}:
        _fail(f"{source}: start", f"expected a mapping of x, y, z (m), got {start!r}")
    start = {k: _num(v, f"{source}: start.{k}") for k, v in start.items()}
    if any(v < 0 for v in start.values()):
        _fail(f"{source}: start", f"expected noise half-widths >= 0, got {start!r}")
    task = Task(id=str(data["id"]), experiment=data["experiment"], group=data["group"],
                instruction=str(data["instruction"]), scenario=str(data["scenario"]),
                time_budget=budget, max_recalls=recalls, checks=checks, randomize=clean,
                description=str(data.get("description", "")), recall_threshold=threshold,
                start=start)
    _check_objects(task, source)
    return task


def _check_objects(task: Task, source: str) -> None:
    from stepstl.errors import ScenarioError
    from stepstl.sim.scenario import load_scenario

    try:
        sc = load_scenario(task.scenario)
    except ScenarioError as exc:
        raise EvalTaskError(f"{source}: scenario {task.scenario!r} cannot be loaded: {exc}") from None
    have = {o.name for o in sc.objects}
    used = set(task.randomize)
    for c in task.checks:
        used |= {n for n in (c.object, c.relative_to, c.around) if n} | set(c.objects)
    bad = sorted(used - have)
    if bad:
        _fail(source, f"object(s) {', '.join(bad)} are not in scenario {task.scenario!r}; its "
                      f"objects: {', '.join(sorted(have))}")


def load_task(path: str | Path) -> Task:
    """Read one task YAML file."""
    import yaml

    p = Path(path)
    try:
        data = yaml.safe_load(p.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        raise EvalTaskError(f"{p}: not valid YAML: {exc}") from None
    return task_from_dict(data, source=str(p))


def builtin_tasks(experiment: str | None = None) -> list[Task]:
    """Every task file shipped under ``stepstl/eval/tasks/`` (optionally of one experiment),
    sorted by id."""
    if experiment is not None and experiment not in EXPERIMENTS:
        raise EvalTaskError(f"unknown experiment {experiment!r}; expected one of "
                            f"{', '.join(EXPERIMENTS)}")
    folder = resources.files("stepstl.eval") / "tasks"
    tasks = [load_task(Path(str(f))) for f in folder.iterdir() if f.name.endswith(".yaml")]
    tasks = [t for t in tasks if experiment is None or t.experiment == experiment]
    return sorted(tasks, key=lambda t: t.id)
