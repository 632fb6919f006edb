"""Run report: plots and an HTML page from a run's history, plan and scene.

``write_report(out_dir, plan, scene, records, episode)`` writes

- ``trajectory.png``: a top-down view of the table workspace, every entity's footprint
  coloured by role (obstacles with their keep-out circle dashed), the plan's motion targets,
  the end-effector trajectory coloured by subtask, and events;
- ``robustness.png``: one panel per subtask, one band per clause (``rho_lo`` .. ``rho_hi``
  from the history, infinite bounds clipped to the panel), the zero line and events as
  vertical lines;
- ``index.html``: a plain page linking the plots, the video and the history file (relative
  links) with the plan's formulas, the episode status and any recall feedback.

matplotlib (Agg backend) is imported inside the plotting functions only, so importing
:mod:`stepstl.runtime` stays light.
"""

from __future__ import annotations

import html
import logging
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from stepstl.compiler.plan import Plan
from stepstl.errors import StepError, fresh_output, require_package
from stepstl.runtime.loop import Episode
from stepstl.runtime.records import EventKind, HistoryRecord
from stepstl.textio import printable
from stepstl.world.scene import Role, Scene

log = logging.getLogger(__name__)

#: Footprint colours by entity role.
ROLE_COLORS = {Role.MANIPULATED: "tab:blue", Role.SUPPORT: "tab:olive",
               Role.GOAL_REGION: "tab:green", Role.OBSTACLE: "tab:red"}
#: Event markers (matplotlib marker, colour) on the trajectory and robustness plots.
EVENT_STYLE = {EventKind.START: ("o", "black"), EventKind.COMPLETION: ("*", "tab:green"),
               EventKind.VIOLATION: ("X", "tab:red"), EventKind.TIMEOUT: ("s", "tab:orange"),
               EventKind.SWITCH: ("D", "tab:purple"), EventKind.RECALL: ("v", "tab:brown"),
               EventKind.REPLAN: ("^", "tab:cyan"), EventKind.SETTLED: ("P", "tab:olive"),
               EventKind.INTERRUPTED: ("x", "tab:gray"),
               EventKind.FALLBACK: ("d", "tab:pink")}
#: Default avoid margin (m) when the plan does not say (matches the ``avoid`` predicate).
_AVOID_MARGIN = 0.05

TRAJECTORY_PNG = "trajectory.png"
ROBUSTNESS_PNG = "robustness.png"
INDEX_HTML = "index.html"
_STYLE = ("<style>body{font-family:sans-serif;max-width:1000px;margin:auto}"
          "pre{background:#f4f4f4;padding:6px;white-space:pre-wrap}"
          "table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:3px}</style>")


class ReportError(StepError, ValueError):
    """The report cannot be drawn from what was given (no history records, ...)."""


def _pyplot():
    require_package("matplotlib", extra="sim", purpose="drawing run reports")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _check_records(records: Sequence[HistoryRecord]) -> None:
    if not records:
        raise ReportError("no history records to draw; the run must record at least one step "
                          "(RunConfig.history_path or Episode.history)")


def motion_targets(plan: Plan, scene: Scene) -> list[tuple[int, str, tuple[float, float, float]]]:
    """``(subtask index, label, target xyz)`` of every subtask that moves somewhere.

    A target anchored to a reference entity is the reference's pose in ``scene`` plus the
    motion's offset; an absolute target is the motion's point.
    """
    out = []
    for sub in plan.subtasks:
        m = sub.motion
        if m is None:
            continue
        if m.reference is not None and m.reference in scene:
            ref = scene.get(m.reference).position
            point = tuple(float(r + o) for r, o in zip(ref, m.offset))
            label = f"{sub.index}: {m.reference}+offset"
        else:
            point = tuple(float(v) for v in m.point)
            label = f"{sub.index}: point"
        out.append((sub.index, label, point))
    return out


def keep_out_radii(plan: Plan, scene: Scene) -> dict[str, float]:
    """``{obstacle: radius}`` of the end effector's keep-out circle of every avoided entity.

    Read from the plan's ``avoid`` channels (obstacle radius + end-effector radius + margin);
    obstacles of the scene the plan never avoids get the predicate's default margin.
    """
    ee = scene.platform.ee_radius
    radii: dict[str, float] = {}
    for sub in plan.subtasks:
        for inst in sub.channels.values():
            if inst.predicate != "avoid":
                continue
            kw = inst.kwargs
            name = kw.get("obstacle")
            if name in scene:
                r = scene.get(name).geometry.radius + ee + float(kw.get("margin", _AVOID_MARGIN))
                radii[name] = max(r, radii.get(name, 0.0))
    for ent in scene.with_role(Role.OBSTACLE):
        radii.setdefault(ent.name, ent.geometry.radius + ee + _AVOID_MARGIN)
    return radii


def plot_trajectory(path: str | Path, plan: Plan, scene: Scene,
                    records: Sequence[HistoryRecord], *, size: tuple[int, int] = (800, 640),
                    overwrite: bool = False) -> Path:
    """Draw the top-down trajectory plot as a PNG of ``size`` (width, height) pixels.

    Entities are drawn at their poses in the last record (the live scene), falling back to
    ``scene``'s poses.

    Raises:
        ReportError: ``records`` is empty.
        OutputExistsError: ``path`` exists and ``overwrite`` is false.
    """
    _check_records(records)
    plt = _pyplot()
    from matplotlib.patches import Circle, Rectangle

    path = fresh_output(path, overwrite=overwrite)
    dpi = 100
    fig, ax = plt.subplots(figsize=(size[0] / dpi, size[1] / dpi), dpi=dpi)
    try:
        p = scene.platform
        lo, hi = p.workspace_lo, p.workspace_hi
        ax.add_patch(Rectangle((lo[0], lo[1]), hi[0] - lo[0], hi[1] - lo[1], fill=True,
                               facecolor="0.95", edgecolor="0.4", label="workspace"))
        last = records[-1].observation
        keep = keep_out_radii(plan, scene)
        for ent in scene.entities:
            x, y = last[ent.name][:2] if ent.name in last else ent.position[:2]
            color = ROLE_COLORS.get(ent.role, "0.5")
            ax.add_patch(Circle((x, y), ent.geometry.radius, color=color, alpha=0.45))
            if ent.name in keep:
                ax.add_patch(Circle((x, y), keep[ent.name], fill=False, edgecolor=color,
                                    linestyle="--", linewidth=1.2))
            ax.annotate(ent.name, (x, y), fontsize=7, ha="center", va="center")
        for color_key, role in ((r.value, r) for r in ROLE_COLORS):
            ax.plot([], [], "o", color=ROLE_COLORS[role], alpha=0.45, label=color_key)
        for i, (_, label, point) in enumerate(motion_targets(plan, scene)):
            ax.plot(point[0], point[1], "x", color="black", markersize=9, mew=2,
                    label="target" if i == 0 else None)
            ax.annotate(label, point[:2], textcoords="offset points", xytext=(6, 6), fontsize=7)
        cmap = plt.get_cmap("viridis")
        segments: dict[int, list[tuple[float, float]]] = {}
        for r in records:
            segments.setdefault(r.subtask, []).append(tuple(r.robot["ee_position"][:2]))
        n = max(len(segments), 1)
        for j, (idx, pts) in enumerate(sorted(segments.items())):
            xs, ys = zip(*pts)
            ax.plot(xs, ys, "-", color=cmap(j / max(n - 1, 1)), linewidth=2,
                    label=f"ee, subtask {idx}")
        seen: set[EventKind] = set()
        for r in records:
            for e in r.events:
                marker, color = EVENT_STYLE.get(e.kind, ("o", "black"))
                x, y = r.robot["ee_position"][:2]
                ax.plot(x, y, marker, color=color, markersize=8,
                        label=e.kind.value if e.kind not in seen else None)
                seen.add(e.kind)
        pad = 0.05
        ax.set_xlim(lo[0] - pad, hi[0] + pad)
        ax.set_ylim(lo[1] - pad, hi[1] + pad)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_title(printable(plan.instruction) or "trajectory", fontsize=9)
        ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        fig.tight_layout()
        fig.savefig(path, dpi=dpi)
    finally:
        plt.close(fig)
    return path


def _clip_bounds(values: Sequence[float]) -> tuple[float, float]:
    finite = [v for v in values if math.isfinite(v)]
    if not finite:
        return -1.0, 1.0
    lo, hi = min(finite + [0.0]), max(finite + [0.0])
    pad = 0.1 * (hi - lo) or 0.05
    return lo - pad, hi + pad


def plot_robustness(path: str | Path, records: Sequence[HistoryRecord], *,
                    size: tuple[int, int] = (800, 0), overwrite: bool = False) -> Path:
    """Draw robustness over time: one panel per subtask, one band per clause.

    Each clause (and ``"formula"``, the whole subtask formula) is drawn from its interval
    ``(rho_lo, rho_hi)``: ``rho_hi`` solid, ``rho_lo`` dashed, the band between shaded.
    Infinite bounds are clipped to the panel's limits. Events are vertical lines.

    Args:
        size: width and height in pixels; height 0 means 240 pixels per panel.

    Raises:
        ReportError: ``records`` is empty.
        OutputExistsError: ``path`` exists and ``overwrite`` is false.
    """
    _check_records(records)
    plt = _pyplot()
    import numpy as np

    path = fresh_output(path, overwrite=overwrite)
    groups: dict[int, list[HistoryRecord]] = {}
    for r in records:
        groups.setdefault(r.subtask, []).append(r)
    width, height = size[0], size[1] or 240 * len(groups) + 40
    dpi = 100
    fig, axes = plt.subplots(len(groups), 1, figsize=(width / dpi, height / dpi), dpi=dpi,
                             squeeze=False)
    try:
        for ax, (idx, recs) in zip(axes[:, 0], sorted(groups.items())):
            t = np.array([r.time for r in recs])
            labels = list(dict.fromkeys(k for r in recs for k in r.robustness))
            nan = (math.nan, math.nan)
            bounds = {k: np.array([r.robustness.get(k, nan) for r in recs], float)
                      for k in labels}
            ylo, yhi = _clip_bounds([v for b in bounds.values() for v in b.ravel()])
            for j, k in enumerate(labels):
                b = np.clip(bounds[k], ylo, yhi)  # +-inf -> the panel's edge; nan stays a gap
                color = "black" if k == "formula" else f"C{j % 10}"
                ax.plot(t, b[:, 1], "-", color=color, linewidth=1.5, label=k)
                ax.plot(t, b[:, 0], "--", color=color, linewidth=1.0)
                ax.fill_between(t, b[:, 0], b[:, 1], color=color, alpha=0.12)
            ax.axhline(0.0, color="0.3", linewidth=0.8)
            seen: set[EventKind] = set()
            for r in recs:
                for e in r.events:
                    _, color = EVENT_STYLE.get(e.kind, ("o", "black"))
                    ax.axvline(r.time, color=color, linestyle=":", linewidth=1.2,
                               label=e.kind.value if e.kind not in seen else None)
                    seen.add(e.kind)
            ax.set_ylim(ylo, yhi)
            ax.set_ylabel("robustness (m)\nsolid: rho_hi, dashed: rho_lo", fontsize=8)
            ax.set_title(printable(f"subtask {idx}: {recs[0].description}"), fontsize=9)
            ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        axes[-1, 0].set_xlabel("time (s)")
        fig.tight_layout()
        fig.savefig(path, dpi=dpi)
    finally:
        plt.close(fig)
    return path


def _link(name: str | None, text: str) -> str:
    if name is None:
        return f"<li>{html.escape(text)}: not written</li>"
    q = html.escape(name, quote=True)
    return f'<li><a href="{q}">{html.escape(text)}</a> ({html.escape(name)})</li>'


def write_html(path: str | Path, plan: Plan, episode: Episode | None, *,
               files: dict[str, str | None], overwrite: bool = False,
               records: Sequence[HistoryRecord] = ()) -> Path:
    """Write the report page.

    Args:
        files: ``{"trajectory" | "robustness" | "video" | "history": relative name or None}``.
        records: the history records; their whole-task invariants (finished goals kept,
            objects not to disturb) are tabulated: least margin, when, and the last one.

    Raises:
        OutputExistsError: ``path`` exists and ``overwrite`` is false.
    """
    path = fresh_output(path, overwrite=overwrite)
    def esc(text: str, quote: bool = True) -> str:  # lone surrogates as \udcxx escapes
        return html.escape(printable(text), quote=quote)
    parts = ["<!DOCTYPE html>", "<html><head><meta charset='utf-8'>",
             f"<title>stepstl run: {esc(plan.instruction)}</title>",
             _STYLE,
             "</head><body>", f"<h1>{esc(plan.instruction)}</h1>"]
    if episode is not None:
        parts.append(f"<p>Episode status: <b id='status'>{esc(episode.status.value)}</b>, "
                     f"{episode.steps} steps ({episode.steps * plan.dt:.2f} s).</p>")
        parts.append("<table><tr><th>subtask</th><th>skill</th><th>status</th><th>steps</th>"
                     "<th>robustness</th></tr>")
        for o in episode.outcomes:
            parts.append(f"<tr><td>{o.index}: {esc(o.description)}</td><td>{esc(o.skill)}</td>"
                         f"<td>{esc(o.status.value)}</td><td>{o.start_step}-{o.end_step}</td>"
                         f"<td>{o.robustness:.4g}</td></tr>")
        parts.append("</table>")
        if episode.status.value == "interrupted":
            parts.append("<p id='interrupted'>The run was interrupted (Ctrl-C or SIGTERM): "
                         "this report covers the steps that ran.</p>")
        recalls = episode.events_of(EventKind.RECALL)
        if recalls or episode.feedback is not None:
            parts.append("<h2>Recall feedback</h2>")
            for e in recalls:
                parts.append(f"<pre>step {e.step}: {esc(e.detail)}</pre>")
            if episode.feedback is not None and not recalls:
                parts.append(f"<pre>{esc(episode.feedback.text())}</pre>")
    parts += _invariants_table(records)
    parts.append("<h2>Files</h2><ul>")
    for key, text in (("trajectory", "trajectory plot"), ("robustness", "robustness plot"),
                      ("video", "front camera video"), ("history", "history (JSON Lines)")):
        parts.append(_link(files.get(key), text))
    parts.append("</ul>")
    if files.get("trajectory"):
        parts.append(f"<h2>Trajectory</h2><img src='{esc(files['trajectory'], quote=True)}' "
                     "alt='top-down trajectory'>")
    if files.get("robustness"):
        parts.append(f"<h2>Robustness</h2><img src='{esc(files['robustness'], quote=True)}' "
                     "alt='robustness over time'>")
    if files.get("video"):
        parts.append(f"<h2>Video</h2><video controls src='{esc(files['video'], quote=True)}'>"
                     "</video>")
    parts.append("<h2>Plan</h2>")
    for sub in plan.subtasks:
        parts.append(f"<h3>{sub.index}: {esc(sub.skill)} &mdash; {esc(sub.description)}</h3>")
        parts.append(f"<pre>{esc(str(sub.formula))}</pre><ul>")
        for i, c in enumerate(sub.clauses):
            parts.append(f"<li><code>{i}.{esc(c.kind)}</code>: <code>{esc(str(c.formula))}"
                         f"</code> &mdash; {esc(c.words)}</li>")
        parts.append("</ul>")
    parts.append("</body></html>")
    path.write_text("\n".join(parts) + "\n", encoding="utf-8")
    return path


def _invariants_table(records: Sequence[HistoryRecord]) -> list[str]:
    """Rows of the whole-task invariants: least margin (and its step), last margin."""
    least: dict[str, tuple[float, int]] = {}
    final: dict[str, float] = {}
    for r in records:
        for k, v in r.invariants.items():
            if k not in least or v < least[k][0]:
                least[k] = (v, r.step)
            final[k] = v
    if not least:
        return []
    out = ["<h2>Whole-task invariants</h2>",
           ("<p>Finished goals kept (<code>kept.*</code>) and objects not to disturb "
            "(<code>undisturbed.*</code>), margins in metres (negative: broken).</p>"),
           ("<table id='invariants'><tr><th>invariant</th><th>least margin</th>"
            "<th>at step</th><th>last margin</th></tr>")]
    for k in sorted(least, key=lambda k: least[k][0]):
        v, step = least[k]
        out.append(f"<tr><td>{html.escape(k)}</td><td>{v:.4g}</td><td>{step}</td>"
                   f"<td>{final[k]:.4g}</td></tr>")
    out.append("</table>")
    return out


def write_report(out_dir: str | Path, plan: Plan, scene: Scene,
                 records: Sequence[HistoryRecord], episode: Episode | None = None, *,
                 video_path: str | Path | None = None, history_path: str | Path | None = None,
                 overwrite: bool = False) -> Path:
    """Write the plots and ``index.html`` into ``out_dir``; return the page's path.

    Args:
        out_dir: the report folder (created).
        plan: the plan that ran (``episode.plan`` after replanning).
        scene: the scene the plan was compiled against (geometry, roles, workspace).
        records: the history records, oldest first (e.g. :func:`read_history`).
        episode: the run's result, for status, outcomes and feedback (optional).
        video_path, history_path: files to link; linked relative to ``out_dir``.

    Raises:
        ReportError: ``records`` is empty.
        OutputExistsError: a report file exists and ``overwrite`` is false.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    plot_trajectory(out / TRAJECTORY_PNG, plan, scene, records, overwrite=overwrite)
    plot_robustness(out / ROBUSTNESS_PNG, records, overwrite=overwrite)
    files: dict[str, Any] = {"trajectory": TRAJECTORY_PNG, "robustness": ROBUSTNESS_PNG,
                             "video": _relative(video_path, out),
                             "history": _relative(history_path, out)}
    return write_html(out / INDEX_HTML, plan, episode, files=files, overwrite=overwrite,
                      records=records)


def _relative(path: str | Path | None, base: Path) -> str | None:
    if path is None:
        return None
    p = Path(path)
    try:
        return p.resolve().relative_to(base.resolve()).as_posix()
    except ValueError:
        return p.as_posix()
