"""Ground truth for whole runs: instructions on randomized layouts, judged from the simulator.

Each trial plans an instruction with the offline formalizer on a layout drawn with a random
seed, runs it exactly as ``stepstl run`` does (STL-guided MPC, the monitor, recalls answered by
the formalizer), then holds the arm still for a settle second and judges the *settled* MuJoCo
state. The checks below read ``env.model`` / ``env.data`` directly (body positions, contacts of
the finger pads, the tool site) and never the predicate library or the planner's scene:

- ``error``: distance in the table plane from the instruction's target (the reference's
  starting position plus the offset, a container's centre, a base's centre), with the object
  resting (upright, at its own half-height above what it rests on);
- ``displaced``: how far every object the instruction does not move ended from where it started;
- ``keep_out``: the deepest entry of the gripper (tool point, palm half-diagonal) or the carried
  object (its circumscribed radius) into an avoided entity's circle (radius + the user's margin);
- ``clearance``: the least height of the carried object over the objects it passed above;
- ``speed``: the largest tool speed (finite differences of the tool site);
- ``drop``: per release (both finger pads lose contact with the object), how far the object's
  centre was above where it came to rest;
- ``release_time``: when the last release of the placed object happened, against the window.

Usage::

    python bench/ground_truth.py --trials 1 --out bench/results/gt.jsonl       # every pair once
    python bench/ground_truth.py --only 0,4 --layouts tabletop --trials 1       # a few
    python bench/ground_truth.py --rotate 1 --only 0,1,2 --out x.jsonl           # one layout each
    python bench/ground_truth.py --summary bench/results/gt.jsonl                # the tables

Instructions and layouts were written before any tuning; ``HELD_OUT`` (every fourth
instruction) was never used to tune anything, and is reported separately.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
LAYOUTS = ("tabletop", str(HERE / "layouts" / "gt_mirror.yaml"),
           str(HERE / "layouts" / "gt_shuffle.yaml"))


@dataclass(frozen=True)
class Case:
    """One instruction and what a correct execution leaves behind.

    Attributes:
        text: the instruction (accepted by the offline formalizer on every layout).
        family: constraint family, for the report.
        offset: ``(object, reference, dx, dy)``: the object rests at the reference's start + (dx, dy).
        inside: ``(object, container)``: the object rests inside the container's opening.
        on: ``(object, base)``: the object rests centred on the base (a stack).
        keep_out: ``(entity, margin)``: the gripper and carried object stay out of its circle
            (``margin`` 0 for a plain "avoiding X": docs/semantics.md gives it no distance
            beyond the footprints; the first version of this script assumed 5 cm).
        clearance: height the carried object keeps above other objects it passes over, m.
        speed: the tool's speed limit, m/s.
        window: ``(object, lo, hi)``: the object's last release happens in [lo, hi] s.
    """

    text: str
    family: str
    offset: tuple[tuple[str, str, float, float], ...] = ()
    inside: tuple[tuple[str, str], ...] = ()
    on: tuple[tuple[str, str], ...] = ()
    keep_out: tuple[tuple[str, float], ...] = ()
    clearance: float | None = None
    speed: float | None = None
    window: tuple[tuple[str, float, float], ...] = ()

    @property
    def moved(self) -> set[str]:
        return ({o[0] for o in self.offset} | {o[0] for o in self.inside}
                | {o[0] for o in self.on})


CASES: tuple[Case, ...] = (
    Case("put the red cube 8 cm left of the pink mug", "offset",
         offset=(("red_cube", "pink_mug", -0.08, 0.0),)),
    Case("place the green cube 12 cm in front of the plate", "offset",
         offset=(("green_cube", "plate", 0.0, -0.12),)),
    Case("put the blue cube 8 cm in front of the pink mug", "offset",
         offset=(("blue_cube", "pink_mug", 0.0, -0.08),)),
    Case("move the red cube 6 cm behind the green cube", "offset",
         offset=(("red_cube", "green_cube", 0.0, 0.06),)),
    Case("put the red cube 5 cm left of the blue cube", "offset",
         offset=(("red_cube", "blue_cube", -0.05, 0.0),)),
    Case("put the green cube in the white bowl", "receptacle",
         inside=(("green_cube", "white_bowl"),)),
    Case("put the red cube on the plate", "receptacle", inside=(("red_cube", "plate"),)),
    Case("put the blue cube in the tray", "receptacle", inside=(("blue_cube", "tray"),)),
    Case("Within 5 to 8 seconds, put the red cube 8 cm left of the pink mug while avoiding "
         "the stove", "timing+avoid", offset=(("red_cube", "pink_mug", -0.08, 0.0),),
         keep_out=(("stove", 0.0),), window=(("red_cube", 5.0, 8.0),)),
    Case("put the red cube in the tray while avoiding the pink mug", "avoid",
         inside=(("red_cube", "tray"),), keep_out=(("pink_mug", 0.0),)),
    Case("put the green cube on the plate, avoiding the stove", "avoid",
         inside=(("green_cube", "plate"),), keep_out=(("stove", 0.0),)),
    Case("put the blue cube on the plate, keeping 5 cm above the other objects", "clearance",
         inside=(("blue_cube", "plate"),), clearance=0.05),
    Case("put the red cube in the blue bowl, keeping 3 cm above the other objects",
         "clearance", inside=(("red_cube", "blue_bowl"),), clearance=0.03),
    Case("slowly put the green cube in the tray", "speed", inside=(("green_cube", "tray"),),
         speed=0.1),
    Case("put the red cube 10 cm in front of the pink mug at most 15 cm/s", "speed",
         offset=(("red_cube", "pink_mug", 0.0, -0.10),), speed=0.15),
    Case("put the green cube in the tray no sooner than 4 seconds and no later than 10 "
         "seconds", "timing", inside=(("green_cube", "tray"),),
         window=(("green_cube", 4.0, 10.0),)),
    Case("between 4 and 7 seconds, put the blue cube in the blue bowl", "timing",
         inside=(("blue_cube", "blue_bowl"),), window=(("blue_cube", 4.0, 7.0),)),
    Case("put the red cube in the white bowl within 6 seconds", "timing",
         inside=(("red_cube", "white_bowl"),), window=(("red_cube", 0.0, 6.0),)),
    Case("stack the red cube on the green cube", "stack", on=(("red_cube", "green_cube"),)),
    Case("put the blue cube on the green cube", "stack", on=(("blue_cube", "green_cube"),)),
    Case("stack red on green on blue", "stack",
         on=(("green_cube", "blue_cube"), ("red_cube", "green_cube"))),
    Case("put the red cube in the white bowl, then put the blue cube in the blue bowl", "sort",
         inside=(("red_cube", "white_bowl"), ("blue_cube", "blue_bowl"))),
    Case("put the blue cube in the blue bowl or on the plate", "or",
         inside=(("blue_cube", "blue_bowl"),)),
    Case("put the green cube in the blue bowl if the blue bowl is empty, otherwise put it on "
         "the plate", "if", inside=(("green_cube", "blue_bowl"),)),
)

#: Never tuned on: every fourth instruction.
HELD_OUT = frozenset(range(3, len(CASES), 4))

#: Pass thresholds (the issue's targets).
MAX_ERROR = 0.01         # placement error at rest, m (the place skill's default tolerance)
MAX_DISPLACED = 0.01     # any object the instruction does not move, m
MAX_DROP = 0.015         # object centre above its resting height at release, m
SETTLE_S = 1.0           # held still after the run before judging, s
REST_SPEED = 0.005       # every object slower than this at judgement, m/s
RELEASE_FRAMES = 25      # a release: both pads off the object for this many steps (0.5 s)


class Observer:
    """Reads the MuJoCo state directly: bodies by name, finger-pad contacts, the tool site."""

    def __init__(self, env: Any) -> None:
        import mujoco

        self.mj = mujoco
        self.env = env
        m = env.model
        self.names = [o.name for o in env.scenario.objects]
        self.body = {n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n) for n in self.names}
        self.pads = (mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "finger_left_pad"),
                     mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "finger_right_pad"))
        self.tcp = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "tcp")
        palm = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "palm")
        self.palm_radius = float(math.hypot(*m.geom_size[palm][:2]))
        self.geoms = {n: [g for g in range(m.ngeom) if m.geom_bodyid[g] == b]
                      for n, b in self.body.items()}
        self.extent = {n: self._extent(n) for n in self.names}

    def _extent(self, name: str) -> tuple[float, float, float]:
        """(footprint radius, half-height, opening radius) from the body's geoms (body frame)."""
        m = self.env.model
        xy, lo, hi = 0.0, math.inf, -math.inf
        for g in self.geoms[name]:
            pos, size, kind = m.geom_pos[g], m.geom_size[g], m.geom_type[g]
            if kind == self.mj.mjtGeom.mjGEOM_BOX:
                r, hz = math.hypot(abs(pos[0]) + size[0], abs(pos[1]) + size[1]), size[2]
            elif kind == self.mj.mjtGeom.mjGEOM_CYLINDER:
                r, hz = math.hypot(pos[0], pos[1]) + size[0], size[1]
            else:
                continue
            xy = max(xy, r)
            lo, hi = min(lo, pos[2] - hz), max(hi, pos[2] + hz)
        return xy, 0.5 * (hi - lo), xy - 0.005

    def positions(self) -> dict[str, np.ndarray]:
        return {n: self.env.data.xpos[b].copy() for n, b in self.body.items()}

    def upright(self, name: str) -> bool:
        return float(self.env.data.xmat[self.body[name]].reshape(3, 3)[2, 2]) > 0.98

    def tool(self) -> np.ndarray:
        return self.env.data.site_xpos[self.tcp].copy()

    def grasped(self) -> set[str]:
        d = self.env.data
        touch: dict[int, set[str]] = {self.pads[0]: set(), self.pads[1]: set()}
        owner = {g: n for n, gs in self.geoms.items() for g in gs}
        for i in range(d.ncon):
            a, b = int(d.contact.geom1[i]), int(d.contact.geom2[i])
            for pad, other in ((a, b), (b, a)):
                if pad in touch and other in owner:
                    touch[pad].add(owner[other])
        return touch[self.pads[0]] & touch[self.pads[1]]

    def speeds(self) -> dict[str, float]:
        out = {}
        for n, b in self.body.items():
            v = np.zeros(6)
            self.mj.mj_objectVelocity(self.env.model, self.env.data, self.mj.mjtObj.mjOBJ_BODY,
                                      b, v, 0)
            out[n] = float(np.linalg.norm(v[3:]))
        return out


class Recorded:
    """The environment with every step observed (and nothing else changed)."""

    def __init__(self, env: Any, observer: Observer) -> None:
        self.env, self.obs = env, observer
        self.frames: list[dict[str, Any]] = []

    def capture(self) -> None:
        self.frames.append({"t": self.env.time if not callable(self.env.time) else
                            self.env.time(), "pos": self.obs.positions(),
                            "tool": self.obs.tool(), "held": self.obs.grasped()})

    def reset(self, *, seed=None, options=None):
        out = self.env.reset(seed=seed, options=options)
        self.frames.clear()
        self.capture()
        return out

    def step(self, action):
        out = self.env.step(action)
        self.capture()
        return out

    def observe(self):
        return self.env.observe()

    def robot_state(self):
        return self.env.robot_state()


@dataclass
class Trial:
    case: int
    layout: str
    seed: int
    claimed: bool = False
    error: str | None = None
    checks: dict[str, bool] = field(default_factory=dict)
    values: dict[str, Any] = field(default_factory=dict)
    wall_s: float = 0.0

    @property
    def passed(self) -> bool:
        return self.error is None and self.claimed and all(self.checks.values())


def run_trial(index: int, layout: str, seed: int, max_steps: int = 600) -> Trial:
    from stepstl.compiler import compile_plan
    from stepstl.planner import PlanRequest, make_planner
    from stepstl.runtime import MpcExecutor, Replanner, RunConfig, run
    from stepstl.sim import make_env

    case = CASES[index]
    trial = Trial(index, Path(layout).stem, seed)
    t0 = time.perf_counter()
    env = make_env(layout, control="velocity")
    try:
        obs = Observer(env)
        rec = Recorded(env, obs)
        rec.reset(seed=seed)
        scene = env.observe()
        planner = make_planner("rules")
        request = PlanRequest(case.text, scene)
        spec = planner.plan(request)
        plan = compile_plan(spec, request.catalog, scene)
        episode = run(plan, rec, {"mpc": MpcExecutor(dt=plan.dt)},
                      config=RunConfig(max_steps=max_steps), reset=False,
                      recall=Replanner(planner, request, spec))
        trial.claimed = episode.succeeded
        width = float(env.gripper_width())
        for _ in range(round(SETTLE_S / env.config.dt)):
            rec.step(np.array([0.0, 0.0, 0.0, 0.0, width]))
        judge(case, obs, rec.frames, trial)
    except Exception as exc:  # a crash is a failed trial, reported with its message
        trial.error = f"{type(exc).__name__}: {str(exc)[:300]}"
    finally:
        env.close()
    trial.wall_s = time.perf_counter() - t0
    return trial


def _xy(a, b) -> float:
    return float(math.hypot(a[0] - b[0], a[1] - b[1]))


def judge(case: Case, obs: Observer, frames: list[dict[str, Any]], trial: Trial) -> None:
    """Fill ``trial.checks`` / ``trial.values`` from the recorded frames (settled at the end)."""
    start, end = frames[0]["pos"], frames[-1]["pos"]
    ext = obs.extent
    speeds = obs.speeds()
    trial.values["max_object_speed"] = max(speeds.values())
    trial.checks["at_rest"] = trial.values["max_object_speed"] < REST_SPEED
    errors: list[float] = []
    for name, ref, dx, dy in case.offset:
        target = (start[ref][0] + dx, start[ref][1] + dy)
        errors.append(_xy(end[name], target))
        rests = abs(end[name][2] - ext[name][1]) < 0.003 and obs.upright(name)
        trial.checks[f"{name}_rests_on_table"] = bool(rests)
    for name, box in case.inside:
        d = _xy(end[name], end[box])
        errors.append(d)
        room = ext[box][2] - ext[name][0] * (1 / math.sqrt(2))  # the cube's half side
        trial.checks[f"{name}_inside_{box}"] = bool(
            d < room and end[name][2] < end[box][2] + ext[box][1] + ext[name][1] + 0.003
            and obs.upright(name))
    for name, base in case.on:
        errors.append(_xy(end[name], end[base]))
        gap = end[name][2] - end[base][2] - ext[name][1] - ext[base][1]
        trial.checks[f"{name}_on_{base}"] = bool(abs(gap) < 0.004 and obs.upright(name))
    trial.values["errors"] = errors
    trial.checks["placement_error"] = bool(errors) and max(errors) < MAX_ERROR
    others = [n for n in obs.names if n not in case.moved]
    shift = {n: _xy(end[n], start[n]) for n in others}
    trial.values["displaced"] = max(shift.values(), default=0.0)
    trial.values["displaced_name"] = max(shift, key=shift.get) if shift else None
    trial.checks["nothing_else_moved"] = trial.values["displaced"] <= MAX_DISPLACED
    # releases: an object that both pads touched stops being touched by both
    # (a release counts when the pads stay off it for RELEASE_FRAMES: a grasp that flickers
    # while closing is not one); the drop is measured to where it rests RELEASE_FRAMES later
    drops: list[float] = []
    last_release: dict[str, float] = {}
    for k in range(1, len(frames)):
        for name in frames[k - 1]["held"] - frames[k]["held"]:
            later = frames[k:k + RELEASE_FRAMES]
            if any(name in f["held"] for f in later):
                continue
            rest = frames[min(k + RELEASE_FRAMES, len(frames) - 1)]["pos"][name]
            drops.append(float(frames[k]["pos"][name][2] - rest[2]))
            last_release[name] = frames[k]["t"] - frames[0]["t"]
    trial.values["drops"] = drops
    trial.checks["set_down"] = all(d <= MAX_DROP for d in drops)
    for entity, margin in case.keep_out:
        c, r = start[entity], ext[entity][0] + margin
        deepest = 0.0
        for f in frames:
            deepest = max(deepest, r + obs.palm_radius - _xy(f["tool"], c))
            for h in f["held"]:
                deepest = max(deepest, r + ext[h][0] - _xy(f["pos"][h], c))
        trial.values[f"keep_out_{entity}"] = deepest
        trial.checks[f"keep_out_{entity}"] = deepest <= 0.0
    if case.clearance is not None:
        least = math.inf
        for f in frames:
            for h in f["held"]:
                for n in obs.names:
                    if n == h or n in case.moved or any(n == b for _, b in case.inside):
                        continue
                    if _xy(f["pos"][h], f["pos"][n]) < ext[h][0] + ext[n][0]:
                        gap = (f["pos"][h][2] - ext[h][1]) - (f["pos"][n][2] + ext[n][1])
                        least = min(least, gap)
        trial.values["clearance"] = least
        trial.checks["clearance"] = least >= case.clearance - 0.005
    if case.speed is not None:
        dt = frames[1]["t"] - frames[0]["t"]
        fastest = max(float(np.linalg.norm(b["tool"] - a["tool"])) / dt
                      for a, b in zip(frames, frames[1:]))
        trial.values["max_speed"] = fastest
        trial.checks["speed"] = fastest <= case.speed * 1.05
    for name, lo, hi in case.window:
        t = last_release.get(name)
        trial.values[f"release_time_{name}"] = t
        trial.checks[f"window_{name}"] = t is not None and lo <= t <= hi


def summarize(trials: list[dict[str, Any]]) -> str:
    lines = []
    for label, pick in (("tuned", lambda t: t["case"] not in HELD_OUT),
                        ("held out", lambda t: t["case"] in HELD_OUT), ("all", lambda t: True)):
        part = [t for t in trials if pick(t)]
        if not part:
            continue
        errors = sorted(e for t in part for e in t["values"].get("errors", []))
        drops = sorted(d for t in part for d in t["values"].get("drops", []))
        passed = sum(t["passed"] for t in part)
        disp = max((t["values"].get("displaced", math.inf) for t in part), default=math.nan)

        def q(xs, p):
            return xs[min(len(xs) - 1, int(round(p * (len(xs) - 1))))] if xs else math.nan

        lines.append(
            f"| {label} | {len(part)} | {passed} ({100 * passed / len(part):.0f} %) | "
            f"{1e3 * q(errors, 0.5):.1f} | {1e3 * q(errors, 0.95):.1f} | {1e3 * disp:.1f} | "
            f"{1e3 * q(drops, 0.5):.1f} / {1e3 * (drops[-1] if drops else math.nan):.1f} |")
    head = ("| split | trials | pass every check | median error mm | p95 error mm | "
            "largest other displacement mm | release height median / max mm |\n"
            "|---|---|---|---|---|---|---|")
    fails: dict[str, int] = {}
    for t in trials:
        if t["error"]:
            fails["crash"] = fails.get("crash", 0) + 1
        elif not t["claimed"]:
            fails["run reported failure"] = fails.get("run reported failure", 0) + 1
        for k, ok in t["checks"].items():
            if not ok:
                key = k.split("_")[0] if k.startswith(("keep", "window")) else k
                fails[key] = fails.get(key, 0) + 1
    tail = "\n\nfailed checks: " + (", ".join(f"{k} {v}" for k, v in sorted(fails.items()))
                                   or "none")
    return head + "\n" + "\n".join(lines) + tail


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--trials", type=int, default=1, help="random seeds per (instruction, layout)")
    p.add_argument("--only", help="comma-separated instruction indices (default all)")
    p.add_argument("--layouts", help="comma-separated layouts (default the three)")
    p.add_argument("--rotate", type=int, default=0, metavar="R",
                   help="instead of every layout: R layouts per instruction, instruction i on "
                        "layouts i, i+1, ... (mod the number of layouts); for a busy machine")
    p.add_argument("--master-seed", type=int, default=2026, help="draws the layout seeds")
    p.add_argument("--out", default=str(HERE / "results" / "ground_truth.jsonl"))
    p.add_argument("--summary", help="only summarize this JSON Lines file")
    args = p.parse_args(argv)
    if args.summary:
        trials = [json.loads(line) for line in Path(args.summary).read_text().splitlines()]
        print(summarize(trials))
        return 0
    os.environ.setdefault("MUJOCO_GL", "egl")
    only = [int(i) for i in args.only.split(",")] if args.only else list(range(len(CASES)))
    layouts = args.layouts.split(",") if args.layouts else list(LAYOUTS)
    layouts = [str(HERE / "layouts" / f"{x}.yaml") if x.startswith("gt_") and "/" not in x
               else x for x in layouts]
    rng = np.random.default_rng(args.master_seed)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    rows = []
    with out.open("a", encoding="utf-8") as fh:
        for i in only:
            mine = ([layouts[(i + r) % len(layouts)] for r in range(args.rotate)]
                    if args.rotate else layouts)
            for layout in mine:
                for _ in range(args.trials):
                    seed = int(rng.integers(0, 2**31 - 1))
                    t = run_trial(i, layout, seed)
                    row = {"case": t.case, "text": CASES[i].text, "layout": t.layout,
                           "seed": t.seed, "claimed": t.claimed, "error": t.error,
                           "checks": t.checks, "values": t.values, "passed": t.passed,
                           "wall_s": round(t.wall_s, 1)}
                    rows.append(row)
                    fh.write(json.dumps(row, default=float) + "\n")
                    fh.flush()
                    bad = [k for k, ok in t.checks.items() if not ok]
                    print(f"[{i:2d}] {t.layout:10s} seed {seed:10d} "
                          f"{'PASS' if t.passed else 'FAIL'} {t.wall_s:5.1f}s "
                          f"{t.error or ''}{'claimed-fail ' if not t.claimed else ''}"
                          f"{' '.join(bad)}", flush=True)
    print(summarize(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
