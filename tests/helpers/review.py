"""What a review page shows in headless Chromium, and checks of its pictures."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest


@dataclass(frozen=True)
class ReviewPageCheck:
    """What a review page showed in headless Chromium (:func:`check_review_page`).

    Attributes
    ----------
    errors : list of str
        Console errors, uncaught exceptions and failed loads.
    requests : list of str
        Every URL the page requested.
    canvas : PIL.Image.Image
        Screenshot of the 3D view's canvas (RGB).
    canvas_after_seek : PIL.Image.Image
        The same after moving the time slider to the end.
    label_boxes : list of (x0, y0, x1, y1)
        The timeline's step labels [CSS px].
    page_png : bytes
        Screenshot of the whole page.
    played : bool
        Pressing play moved the time slider within a few seconds.
    health_runs : list of (int, str)
        The timeline's health row: (level, hover text) per run.
    health_info : str
        The info panel's health line at the start of the run.
    """

    errors: list[str]
    requests: list[str]
    canvas: Any
    canvas_after_seek: Any
    label_boxes: list[tuple[float, float, float, float]]
    page_png: bytes
    played: bool
    health_runs: list[tuple[int, str]]
    health_info: str


def check_review_page(page: Path) -> ReviewPageCheck:
    """Open a review page in headless Chromium and collect what a person would see.

    Skips the test (with the reason) where no Chromium is installed; ``scripts/setup.sh``
    installs Debian's where it runs as root.
    """
    import io

    from PIL import Image

    from probe_tools.review_browser import HeadlessChromium, find_chromium

    if find_chromium() is None:
        pytest.skip(
            "no Chromium installed (apt-get install chromium, or scripts/setup.sh as root); "
            "the review page's browser test needs one"
        )
    with HeadlessChromium(width=1400, height=1000, timeout_s=90) as browser:
        browser.open(page, ready="window.reviewReady === true")
        box = browser.evaluate(
            "(() => { const r = document.getElementById('view3d-canvas')"
            ".getBoundingClientRect(); return {x: r.x, y: r.y, width: r.width, "
            "height: r.height}; })()"
        )
        canvas = Image.open(io.BytesIO(browser.screenshot(box))).convert("RGB")
        labels = browser.evaluate(
            "[...document.querySelectorAll('#timeline .step-label')].map((t) => {"
            " const r = t.getBoundingClientRect(); return [r.left, r.top, r.right, r.bottom]; })"
        )
        health = browser.evaluate(
            "[...document.querySelectorAll('#timeline .health-run')].map((r) =>"
            " [Number(r.dataset.level), r.querySelector('title').textContent])"
        )
        health_info = browser.evaluate("document.getElementById('info-health').textContent")
        page_png = browser.full_page_screenshot()
        renders = browser.evaluate("window.reviewState.renders")
        browser.evaluate("window.reviewSeek(1)")
        browser.wait_for(f"window.reviewState.renders > {renders}")
        after = Image.open(io.BytesIO(browser.screenshot(box))).convert("RGB")
        browser.evaluate("window.reviewSeek(0); document.getElementById('play').click()")
        try:
            browser.wait_for("window.reviewState.x > 0.01")
            played = True
        except Exception:
            played = False
        errors = [f"{e.source}: {e.text}" for e in browser.console if e.level == "error"]
        requests = list(browser.requests)
    return ReviewPageCheck(
        errors,
        requests,
        canvas,
        after,
        [tuple(b) for b in labels],
        page_png,
        played,
        [(int(level), text) for level, text in health],
        health_info,
    )


def mesh_colour_share(image: Any) -> float:
    """Share of pixels of the review's brass mesh colour (#c8b27a, lit: red ≥ green, both
    well above blue), to tell the part from the background, probes, grid and ghost."""
    import numpy as np

    rgb = np.asarray(image, dtype=int)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    brass = (r >= g) & (r - g < 60) & (g - b > 25) & (r > 60)
    return float(brass.mean())


def boxes_overlap(boxes: Sequence[tuple[float, float, float, float]]) -> list[tuple[int, int]]:
    """Pairs of boxes (x0, y0, x1, y1) that overlap (touching edges do not count)."""
    out = []
    for i, a in enumerate(boxes):
        for j in range(i + 1, len(boxes)):
            b = boxes[j]
            if a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]:
                out.append((i, j))
    return out
