"""The review page: one self-contained HTML file with a three.js 3D view and a timeline.

The page opens offline from a file: three.js (vendored, :data:`THREE_DIR`), the page's
script and style (``web/``) and the run's data (:func:`probe_cell.review.view.view_payload`)
are all inlined. three.js is an ES module; the page maps the module names ``three`` and
``three/addons/controls/OrbitControls.js`` to ``data:`` URLs in an import map, so the
unmodified files are used as published. Before inlining, every vendored file is checked
against its sha256 in ``SHA256SUMS`` (``scripts/fetch-three.sh`` re-fetches them).
"""

from __future__ import annotations

import base64
import hashlib
import html
import json
import os
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from probe_cell.errors import RecordingError
from probe_cell.review.data import ROLE_COLOURS, ROLE_NAMES, RunRecording
from probe_cell.scene import ProbeRole

if TYPE_CHECKING:
    from probe_cell.review.closed_loop import ClosedLoopSeries

__all__ = [
    "THREE_DIR",
    "WEB_DIR",
    "closed_loop_table",
    "render_page",
    "three_version",
    "vendored_three",
]

WEB_DIR = Path(__file__).resolve().parents[1] / "web"
THREE_DIR = Path(__file__).resolve().parents[1] / "vendor" / "three"
THREE_FILES = ("three.module.min.js", "OrbitControls.js", "LICENSE")


@cache
def vendored_three() -> dict[str, bytes]:
    """The vendored three.js files, checked against ``SHA256SUMS``.

    Raises
    ------
    RecordingError
        If a file is missing or does not match its recorded sha256 (run
        ``scripts/fetch-three.sh``).
    """
    try:
        sums = dict(
            reversed(line.split(maxsplit=1))
            for line in (THREE_DIR / "SHA256SUMS").read_text().splitlines()
            if line.strip()
        )
        files = {name: (THREE_DIR / name).read_bytes() for name in THREE_FILES}
    except OSError as exc:
        raise RecordingError(
            f"the vendored three.js is incomplete ({exc}); run scripts/fetch-three.sh"
        ) from exc
    for name, data in files.items():
        digest = hashlib.sha256(data).hexdigest()
        if sums.get(name) != digest:
            raise RecordingError(
                f"vendored {THREE_DIR / name} has sha256 {digest}, SHA256SUMS says "
                f"{sums.get(name)}; run scripts/fetch-three.sh"
            )
    return files


def three_version() -> str:
    """The vendored three.js version (``VERSION`` beside the files)."""
    return (THREE_DIR / "VERSION").read_text().split()[0]


def _data_url(js: bytes) -> str:
    return "data:text/javascript;base64," + base64.b64encode(js).decode("ascii")


def _script_text(text: str, what: str) -> str:
    # Inline script bodies end at the first "</script"; nothing of ours may contain one.
    if "</script" in text.lower():
        raise ValueError(f"{what} contains '</script' and cannot be inlined")
    return text


def _json_for_script(data: Any) -> str:
    # "<\/" is JSON for "</", so no string in the data can end the script element early.
    return json.dumps(data, ensure_ascii=False, separators=(",", ":")).replace("</", "<\\/")


def _kv_table(items: dict[str, Any], css: str) -> str:
    rows = "".join(
        f"<tr><th>{html.escape(str(k))}</th><td>{html.escape(str(v))}</td></tr>"
        for k, v in items.items()
    )
    return f'<table class="{css}">{rows}</table>'


def _closed_loop_section(closed_loop: tuple[bytes, dict[str, Any]] | None) -> str:
    if closed_loop is None:
        return ""
    png, table = closed_loop
    src = "data:image/png;base64," + base64.b64encode(png).decode("ascii")
    return (
        "<h2>Closed loop</h2>\n"
        "<p class=\"note\">The running plan's orientations against the camera's measurement "
        "(dots) and the driver's ground truth (line); red lines: replans (a new plan from "
        "the measured pose); triangles: disturbances that fired.</p>\n"
        f'<img class="closed-loop" alt="orientation error over time" src="{src}" '
        'style="max-width:100%">\n' + _kv_table(table, "closed-loop")
    )


def closed_loop_table(series: ClosedLoopSeries) -> dict[str, str]:
    """Rows for the page: plans, each replan and each disturbance with its time."""
    rows = {"plans executed": f"{len(series.plans)} ({len(series.plans) - 1} replans)"}
    for k, plan in enumerate(series.plans[1:], start=1):
        rows[f"replan {k}"] = (
            f"t = {plan.time_s:.2f} s: plan {plan.plan_id!r}, {len(plan.steps)} steps"
        )
    for k, (t, text) in enumerate(series.disturbances, start=1):
        rows[f"disturbance {k}"] = f"t = {t:.2f} s: {text}"
    finite = series.true_deviation[np.isfinite(series.true_deviation)]
    if finite.size:
        rows["largest true deviation from the plan"] = f"{np.degrees(finite.max()):.2f}°"
    if series.measured_to_goal.size:
        rows["last measured error to the goal"] = f"{np.degrees(series.measured_to_goal[-1]):.2f}°"
    return rows


def _steps_table(steps: list[dict]) -> str:
    if not steps:
        return "<p>No plan was recorded.</p>"
    rows = []
    for i, s in enumerate(steps):
        when = (
            f"{s['start_s']:.2f}–{s['end_s']:.2f} s ({s['end_s'] - s['start_s']:.2f} s)"
            if s["start_s"] is not None
            else "not executed"
        )
        forces = "<br>".join(
            f"P{k + 1}: {html.escape(text)}"
            for k, text in enumerate(s["force_text"])
            if text != "–"
        )
        rows.append(
            f'<tr data-seek-step="{i}"><td>{s["number"]}</td><td>{html.escape(s["kind"])}</td>'
            f"<td>{html.escape(when)}</td><td>{html.escape(s['grasp'])}</td>"
            f"<td>{html.escape(s['detail'])}</td><td>{forces or '–'}</td></tr>"
        )
    return (
        '<table class="steps"><thead><tr><th>#</th><th>kind</th><th>when</th>'
        "<th>grasp (probe: contact)</th><th>motion</th><th>force set-points [µN]</th>"
        "</tr></thead><tbody>" + "".join(rows) + "</tbody></table>"
    )


def render_page(
    rec: RunRecording,
    payload: dict[str, Any],
    path: str | os.PathLike,
    *,
    title: str,
    closed_loop: tuple[bytes, dict[str, Any]] | None = None,
) -> Path:
    """Write the self-contained review page.

    Parameters
    ----------
    rec : RunRecording
        For the tables (run metadata, messages per topic, the plan's JSON as recorded).
    payload : dict
        :func:`probe_cell.review.view.view_payload` of the run.
    path : path-like
        The ``.html`` file to write.
    title : str
    closed_loop : (bytes, dict), optional
        A live run's ``closed_loop.png`` and its table (replans, disturbances;
        :func:`closed_loop_table`): shown in a "Closed loop" section.

    Returns
    -------
    Path
        ``path``.
    """
    three = vendored_three()
    import_map = {
        "imports": {
            "three": _data_url(three["three.module.min.js"]),
            "three/addons/controls/OrbitControls.js": _data_url(three["OrbitControls.js"]),
        }
    }
    script = _script_text((WEB_DIR / "review.js").read_text(encoding="utf-8"), "review.js")
    style = (WEB_DIR / "review.css").read_text(encoding="utf-8")
    summary = payload["summary"]
    run = {k: v for k, v in rec.run.items() if k != "plan"}
    version = three_version()
    mu_note = f"μ = {payload['mu']} ({payload['mu_source']})"
    probes = payload["probes"]
    cone_note = (
        f"probe cones drawn {probes[0]['draw_length_um']:.0f} µm long "
        f"(modelled {probes[0]['length_um']:.0f} µm)"
        if probes and probes[0]["axis"] is not None
        else ""
    )
    role_swatches = " · ".join(
        f'<span class="swatch" style="background:{ROLE_COLOURS[r]}"></span>'
        f"{html.escape(ROLE_NAMES[r])}"
        for r in (ProbeRole.HOLDING, ProbeRole.MOVING, ProbeRole.IDLE)
    )
    legend = [
        f"probe cones by role: {role_swatches} · tips and labels P1–P4 in the probes' colours"
    ]
    if payload["contacts"]["ids"]:
        legend.append(
            f"dots: contact points · friction cones at holding contacts ({html.escape(mu_note)})"
            f" · arrows: gait force set-points (1 µN drawn {payload['force_scale_um_per_un']:.0f}"
            " µm long)"
        )
    if payload["goal"] is not None:
        legend.append('<span style="color:#2a9d8f">ghost: the goal pose</span>')
    legend.append(
        f'<span id="grid-note"></span> · {html.escape(cone_note)} · drag to turn, wheel to '
        "zoom, right-drag to pan"
    )
    headline = (
        f"<b>{html.escape(summary['outcome'])}</b> · {html.escape(summary['steps'])} · "
        f"stamps: {html.escape(summary['clock'])}"
    )
    plan_json = json.dumps(rec.plan_document or {}, indent=1)
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{html.escape(title)}</title>
<style>
{style}</style>
<script type="importmap">{json.dumps(import_map)}</script>
</head><body>
<h1>{html.escape(title)}</h1>
<p class="headline">{headline}</p>
<div class="stage">
  <div id="view3d">
    <div class="legend">{"<br>".join(legend)}</div>
  </div>
  <div id="info"></div>
</div>
<div class="controls">
  <button id="play" type="button">▶ play</button>
  <input id="slider" type="range" min="0" max="1000" step="1" value="0"
    aria-label="time (approach squeezed)">
  <select id="speed" aria-label="playback speed"></select>
</div>
<div id="timeline"></div>
<p class="note">Timeline: click or drag to move in time (space: play/pause, ←/→: one
frame). The approach before the first step is squeezed to a grey band; inside the steps,
equal widths are equal times. Times in seconds from the first sample,
{html.escape(summary["clock"])}.</p>
<h2>Summary</h2>
{_kv_table(summary, "summary")}
{_closed_loop_section(closed_loop)}
<h2>Plan steps</h2>
<p class="note">Click a row to jump to its step. Forces are the planner's set-points on
the object (world frame) while a gait's detaching probe pulls off.</p>
{_steps_table(payload["steps"])}
<h2>Run metadata</h2>
{_kv_table(run, "meta")}
<h2>Messages per topic</h2>
{_kv_table(rec.topic_counts, "topics")}
<details><summary>Plan JSON</summary><pre>{html.escape(plan_json)}</pre></details>
<p class="note">Static figures of the same run beside this file: timeline.png,
animation.gif.</p>
<footer>3D view: three.js {html.escape(version)} (MIT License), inlined.
<details><summary>three.js license</summary><pre>{
        html.escape(three["LICENSE"].decode("utf-8"))
    }</pre></details></footer>
<script type="application/json" id="review-data">{_json_for_script(payload)}</script>
<script type="module">
{script}</script>
</body></html>
"""
    path = Path(path)
    path.write_text(page, encoding="utf-8")
    return path
