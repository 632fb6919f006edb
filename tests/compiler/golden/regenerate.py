"""Regenerate the golden compiled plans: ``python tests/compiler/golden/regenerate.py``.

Each ``specs/NAME.json`` (a hand-written task spec for the built-in tabletop scene) is compiled
with the default catalog and its plan text (formulas, windows, anchors, provenance, channels) is
written to ``NAME.txt`` next to this script. Review the diff before committing.
"""

from __future__ import annotations

from pathlib import Path

HERE = Path(__file__).resolve().parent


def render(spec_path: Path) -> str:
    """The golden text for one spec file."""
    from stepstl.compiler import compile_plan
    from stepstl.skills import default_catalog
    from stepstl.world import tabletop_scene

    plan = compile_plan(spec_path.read_text(encoding="utf-8"), default_catalog(), tabletop_scene())
    return plan.text() + "\n"


def main() -> None:
    for spec in sorted((HERE / "specs").glob("*.json")):
        out = HERE / f"{spec.stem}.txt"
        out.write_text(render(spec), encoding="utf-8")
        print(f"wrote {out.relative_to(HERE)}")


if __name__ == "__main__":
    main()
