"""Review of a recorded run: ``index.html`` (the main review), ``timeline.png``, ``animation.gif``.

``probe-review RUN.mcap --output DIR`` writes the three files. The work is split by job:

- :mod:`probe_cell.review.data`: the recording as arrays, its plan read by the typed
  reader; poses, steps and roles at a time;
- :mod:`probe_cell.review.closed_loop`: a live run's closed-loop series (measured vs
  planned orientation, replans, disturbances);
- :mod:`probe_cell.review.timeline`: the timeline's axis, label rows and frame choice;
- :mod:`probe_cell.review.view`: the data of the page's 3D view and timeline (JSON);
- :mod:`probe_cell.review.page`: the self-contained HTML page (three.js inlined);
- :mod:`probe_cell.review.figures`: the static PNG timeline, GIF animation and
  closed-loop PNG.

This module only ties them together (:func:`render_review`) and is the ``probe-review``
console script. Pure Python (no rclpy): a recording can be reviewed on any machine that
has the Python dependencies.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from probe_cell.errors import RecordingError
from probe_cell.mcap_io.layout import Source
from probe_cell.review.closed_loop import load_closed_loop
from probe_cell.review.data import load_recording
from probe_cell.review.figures import render_animation, render_closed_loop, render_timeline
from probe_cell.review.page import closed_loop_table, render_page
from probe_cell.review.view import MAX_VIEW_FRAMES, view_payload
from probe_cell.scene import object_geometry

__all__ = ["ReviewFiles", "main", "render_review"]


@dataclass(frozen=True)
class ReviewFiles:
    """Paths written by :func:`render_review`.

    Attributes
    ----------
    timeline_png, animation_gif, index_html : Path
    frames : int
        Frames of the GIF.
    geometry : str
        What was drawn for the object (:attr:`ObjectGeometry.source`).
    view_frames : int
        Frames of the page's 3D view.
    closed_loop_png : Path or None
        ``closed_loop.png`` of a live run (measurements recorded), else None.
    """

    timeline_png: Path
    animation_gif: Path
    index_html: Path
    frames: int
    geometry: str
    view_frames: int = 0
    closed_loop_png: Path | None = None


def render_review(
    source: Source,
    output_dir: str | os.PathLike,
    *,
    max_frames: int = 120,
    mesh_search_dirs: Sequence[Path] = (),
    max_view_frames: int = MAX_VIEW_FRAMES,
) -> ReviewFiles:
    """Write ``index.html``, ``timeline.png`` and ``animation.gif`` for a recording.

    Parameters
    ----------
    source : path, bytes or IO[bytes]
        A complete MCAP recording.
    output_dir : path-like
        Created if missing.
    max_frames : int
        Upper bound on the GIF's frames.
    mesh_search_dirs : sequence of Path
        Extra directories for the plan's mesh (the recording's directory is always tried).
    max_view_frames : int
        Upper bound on the frames of the page's 3D view.

    Returns
    -------
    ReviewFiles
    """
    rec = load_recording(source)
    out = Path(output_dir)
    out.mkdir(parents=True, exist_ok=True)
    dirs = list(mesh_search_dirs)
    if isinstance(source, str | os.PathLike):
        dirs.append(Path(source).resolve().parent)
    geometry = object_geometry(rec.plan, dirs)
    png = render_timeline(rec, out / "timeline.png")
    gif, frames, _ = render_animation(
        rec, out / "animation.gif", max_frames=max_frames, geometry=geometry
    )
    payload = view_payload(rec, geometry, max_frames=max_view_frames)
    series = load_closed_loop(source, rec)
    closed_png, closed = None, None
    if series is not None:
        closed_png = render_closed_loop(series, out / "closed_loop.png", rec.object_name)
        closed = (closed_png.read_bytes(), closed_loop_table(series))
    page = render_page(
        rec,
        payload,
        out / "index.html",
        title=f"Probe cell run: {rec.object_name}",
        closed_loop=closed,
    )
    return ReviewFiles(
        png, gif, page, frames, geometry.source, len(payload["frames"]["t"]), closed_png
    )


def main(argv: Sequence[str] | None = None) -> int:
    """``probe-review FILE.mcap --output DIR [--max-frames N] [--mesh-dir DIR]``."""
    parser = argparse.ArgumentParser(
        prog="probe-review",
        description="Render index.html (3D view + timeline), timeline.png and animation.gif "
        "for a recording.",
    )
    parser.add_argument("recording", help="MCAP file")
    parser.add_argument("--output", "-o", required=True, help="output directory")
    parser.add_argument("--max-frames", type=int, default=120, help="GIF frame bound")
    parser.add_argument(
        "--max-view-frames", type=int, default=MAX_VIEW_FRAMES, help="3D view frame bound"
    )
    parser.add_argument(
        "--mesh-dir", action="append", default=[], help="extra directory for the plan's mesh"
    )
    args = parser.parse_args(list(sys.argv[1:] if argv is None else argv))
    try:
        files = render_review(
            args.recording,
            args.output,
            max_frames=args.max_frames,
            mesh_search_dirs=[Path(d) for d in args.mesh_dir],
            max_view_frames=args.max_view_frames,
        )
    except (RecordingError, ValueError) as exc:
        print(f"probe-review: {exc}", file=sys.stderr)
        return 2
    size_kb = files.index_html.stat().st_size / 1024
    print(
        f"probe-review: {files.index_html} ({size_kb:.0f} kB, {files.view_frames} frames, "
        f"{files.geometry})"
    )
    print(f"probe-review: {files.timeline_png}")
    print(f"probe-review: {files.animation_gif} ({files.frames} frames)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
