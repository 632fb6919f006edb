"""How System 1 uses a compiled plan: channels -> signal sample z_t -> robustness.

Run: ``python examples/use_plan.py``
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from stepstl.compiler import check_consistency, compile_plan
from stepstl.skills import default_catalog
from stepstl.stl.robustness import robustness
from stepstl.world import RobotState, tabletop_scene


def main() -> None:
    scene = tabletop_scene()
    spec = (Path(__file__).parent / "specs" / "red_cube_left_of_mug.json").read_text()
    plan = compile_plan(spec, default_catalog(), scene)
    print(plan.text())
    print("consistency:", check_consistency(plan, scene) or "ok")

    place = plan.subtasks[1]
    phi = place.formula_at(150)  # the pick finished at step 150; shift task-anchored windows
    print("active formula:", phi)

    # One sample per control step, the way a monitor sees them: the gripper carries the red cube
    # from its pose straight to 8 cm left of the mug, cutting through the stove's keep-out.
    start = np.array(scene.get("red_cube").position)
    mug = np.array(scene.get("pink_mug").position)
    goal = mug + np.array(place.channels["at_offset.red_cube.pink_mug"].kwargs["offset"])
    samples: dict[str, list[float]] = {name: [] for name in place.channels}
    for t in range(300):
        p = start + (goal - start) * min(t / 200, 1.0)
        state = RobotState(p, np.zeros(3), np.array(0.05), held="red_cube")
        for name, value in place.signals(state, scene).items():
            samples[name].append(float(value))
    trace = {k: np.array(v) for k, v in samples.items()}
    print("robustness:", robustness(phi, trace))
    print("worst stove clearance (m):", trace["avoid.stove"].min())


if __name__ == "__main__":
    main()
