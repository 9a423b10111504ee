"""The reach corpus: seeded generators of CAD-like micro-parts (100–400 µm).

Each *family* is a function ``make_<family>(rng)`` that draws its dimensions from a
:class:`numpy.random.Generator` within ranges a micro-assembly lab meets and builds the
part with shapely profiles, trimesh extrusions and manifold3d booleans
(:mod:`probe_planner.core.solids`). Every part is a closed, outward, watertight mesh in µm
whose largest extent is 100–400 µm and whose thinnest wall is at least 10 µm.

``corpus(seed)`` draws one part of every family. The part of family ``f`` in corpus
``seed`` uses ``numpy.random.default_rng([seed, crc32(f)])``: each family has its own
stream, so adding, removing or changing one family leaves every other part unchanged.
Seed 0 is *the* corpus (the one the planner is tuned on); other seeds give held-out
variants of every family, drawn from the same, deliberately wide ranges (different tooth
counts, hole counts, leg ratios, flats, pins...), to check that what was tuned on seed 0
generalises.

Parts of seed 0 are named after their family (``"gear"``); parts of seed ``s > 0`` are
named ``"<family>-s<s>"`` (``"gear-s3"``), so files, graph caches and report rows of
different seeds never collide.

Command line (``probe-parts`` is the same)::

    python -m probe_tools.parts [--write DIR] [--seed N] [--render PNG] [--family NAME ...]
                                [--contacts] [--walls] [--markdown]

writes one binary PLY per part (µm) into ``DIR``, draws a contact sheet of the parts, and
prints a table of them (``--markdown``: as the table of docs/reach-corpus.md;
``--contacts``: with the number of contact points the planner's sampler finds;
``--walls``: with the thinnest wall).
"""

from __future__ import annotations

import argparse
import math
import os
import pathlib
import sys
import tempfile
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import trimesh
from shapely import affinity
from shapely.geometry import LineString, Point, Polygon, box
from shapely.ops import unary_union

from probe_common.validators import is_integer
from probe_planner.core.mesh import ObjectModel, load_object
from probe_planner.core.solids import (
    QUAD_SEGS,
    cylinder_z,
    difference,
    disc,
    extrude,
    finish_mesh,
    intersection,
    prism_xz,
    union,
)
from probe_tools.mesh_render import draw_mesh, save_png

#: Bounds of a part's largest extent (axis-aligned bounding box side) [µm].
SIZE_RANGE_UM = (100.0, 400.0)

#: Thinnest wall, plate or pin any part may have [µm].
MIN_WALL_UM = 10.0

# A wall's two sides face away from each other within 45° (see wall_thickness).
_WALL_COS = math.cos(math.radians(45.0))


# ---------------------------------------------------------------------------------------
# Building blocks


def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    """One uniform draw from [lo, hi] as a Python float (hi < lo is clamped to lo)."""
    return float(rng.uniform(lo, max(lo, hi)))


def _block(x0: float, y0: float, z0: float, x1: float, y1: float, z1: float) -> trimesh.Trimesh:
    """Axis-aligned box between two corners [µm]."""
    return extrude(box(x0, y0, x1, y1), z0, z1)


def _rotated(mesh: trimesh.Trimesh, angle: float, axis: Sequence[float]) -> trimesh.Trimesh:
    """The mesh rotated by ``angle`` [rad] about ``axis`` through the origin."""
    out = mesh.copy()
    out.apply_transform(trimesh.transformations.rotation_matrix(angle, axis))
    return out


def _stadium(x0: float, y0: float, x1: float, y1: float, width: float) -> Polygon:
    """Slot outline: the segment (x0, y0)–(x1, y1) thickened to ``width`` with round ends."""
    return LineString([(x0, y0), (x1, y1)]).buffer(width / 2.0, quad_segs=QUAD_SEGS)


def _place_discs(
    rng: np.random.Generator, region: Polygon, radii: Sequence[float], gap: float
) -> list[tuple[float, float, float]]:
    """Place circles inside ``region``, each ``gap`` from the boundary and from each other.

    Rejection sampling (40 tries per circle, drawn from ``rng``); a circle that does not
    fit is left out, so fewer circles than asked may come back.

    Returns
    -------
    list of (x, y, r)
        Centres and radii [µm].
    """
    placed: list[tuple[float, float, float]] = []
    for r in radii:
        inner = region.buffer(-(r + gap))
        if inner.is_empty:
            continue
        x0, y0, x1, y1 = inner.bounds
        for _ in range(40):
            x, y = _u(rng, x0, x1), _u(rng, y0, y1)
            if not inner.contains(Point(x, y)):
                continue
            if all(math.hypot(x - px, y - py) >= r + pr + gap for px, py, pr in placed):
                placed.append((x, y, r))
                break
    return placed


def _holes(discs: Sequence[tuple[float, float, float]]) -> Polygon:
    return unary_union([disc(x, y, r) for x, y, r in discs])


def _done(mesh: trimesh.Trimesh, description: str) -> trimesh.Trimesh:
    """Finish a generated mesh (float32 vertices, closed-surface check) and describe it."""
    out = finish_mesh(mesh)
    out.metadata["description"] = description
    return out


def _fmt(*values: float) -> str:
    return " × ".join(f"{v:.0f}" for v in values)


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"


# ---------------------------------------------------------------------------------------
# Prismatic parts


def make_block(rng: np.random.Generator) -> trimesh.Trimesh:
    """Prismatic block with 1–3 vertical through-holes and a slot across its top.

    Length 180–380 µm, width 0.45–0.8 × length, height 0.3–0.7 × width; the slot
    (0.1–0.2 × length wide, 0.25–0.5 × height deep) runs across the width in the block's
    right half, the holes (radius 0.08–0.16 × width) sit at random in the left part,
    at least 10 µm (or 6 % of the width) from every edge and from each other.
    """
    length = _u(rng, 180, 380)
    width = length * _u(rng, 0.45, 0.8)
    height = width * _u(rng, 0.3, 0.7)
    slot_w = length * _u(rng, 0.1, 0.2)
    slot_d = height * _u(rng, 0.25, 0.5)
    wall = max(MIN_WALL_UM, 0.06 * width)
    slot_x = _u(rng, 0.55 * length, length - slot_w / 2 - wall)
    n_holes = int(rng.integers(1, 4))
    radii = [max(8.0, width * _u(rng, 0.08, 0.16)) for _ in range(n_holes)]
    region = box(0, 0, slot_x - slot_w / 2, width)
    discs = _place_discs(rng, region, radii, wall)
    plan = box(0, 0, length, width).difference(_holes(discs))
    body = extrude(plan, 0, height)
    slot_x0, slot_x1 = slot_x - slot_w / 2, slot_x + slot_w / 2
    slot = _block(slot_x0, -1, height - slot_d, slot_x1, width + 1, height + 1)
    return _done(
        difference(body, slot),
        f"block {_fmt(length, width, height)} µm, {_count(len(discs), 'through-hole')} "
        f"Ø{'/'.join(f'{2 * r:.0f}' for *_, r in discs)} µm, "
        f"slot {slot_w:.0f} wide × {slot_d:.0f} deep",
    )


def make_step_block(rng: np.random.Generator) -> trimesh.Trimesh:
    """Stepped block: 1–2 steps down along its length, a keyway below, a blind hole on top.

    Length 180–380 µm, width 0.35–0.7 × length, height 0.3–0.6 × length; each lower step
    0.4–0.85 of the one before; a keyway (0.15–0.35 × width, 0.2–0.4 × the lowest step's
    height deep) runs along the bottom; a blind hole (0.3–0.7 × height deep) pierces the
    top step.
    """
    length = _u(rng, 180, 380)
    width = length * _u(rng, 0.35, 0.7)
    height = length * _u(rng, 0.3, 0.6)
    n_steps = int(rng.integers(1, 3))
    xs = np.sort(rng.uniform(0.3, 0.8, n_steps)) * length
    if n_steps == 2 and xs[1] - xs[0] < 0.15 * length:
        xs[1] = xs[0] + 0.15 * length
    heights = [height]
    for _ in range(n_steps):
        heights.append(heights[-1] * _u(rng, 0.4, 0.85))
    coords = [(0.0, 0.0), (length, 0.0), (length, heights[-1])]
    for i in range(n_steps, 0, -1):
        coords += [(float(xs[i - 1]), heights[i]), (float(xs[i - 1]), heights[i - 1])]
    coords.append((0.0, heights[0]))
    body = prism_xz(coords, 0, width)
    key_w = width * _u(rng, 0.15, 0.35)
    key_d = heights[-1] * _u(rng, 0.2, 0.4)
    key_y = _u(rng, key_w / 2 + MIN_WALL_UM, width - key_w / 2 - MIN_WALL_UM)
    keyway = _block(-1, key_y - key_w / 2, -1, length + 1, key_y + key_w / 2, key_d)
    hole_r = min(0.3 * width, 0.3 * xs[0]) * _u(rng, 0.35, 0.8)
    # The blind hole may sit over the keyway: keep a 10 µm floor between them.
    hole_d = min(height * _u(rng, 0.3, 0.7), height - key_d - MIN_WALL_UM)
    hole_xy = _place_discs(rng, box(0, 0, float(xs[0]), width), [hole_r], MIN_WALL_UM)
    cutters = [keyway]
    cutters += [cylinder_z(x, y, r, height - hole_d, height + 1) for x, y, r in hole_xy]
    return _done(
        difference(body, *cutters),
        f"stepped block {_fmt(length, width, height)} µm, {_count(n_steps, 'step')} down to "
        f"{heights[-1]:.0f} µm, keyway {key_w:.0f} × {key_d:.0f} µm"
        + (f", blind hole Ø{2 * hole_r:.0f} × {hole_d:.0f} µm" if hole_xy else ""),
    )


def _profile_bar(profile: Polygon, length: float) -> trimesh.Trimesh:
    """A profile (XY) extruded along Z over ``length`` [µm]."""
    return extrude(profile, 0.0, length)


def make_l_profile(rng: np.random.Generator) -> trimesh.Trimesh:
    """L (angle) profile bar with unequal legs and thicknesses, inner corner filleted or not.

    Long leg 150–380 µm, short leg 0.35–0.9 × long, leg thicknesses 12 µm – 0.25 × the
    short leg, length 0.3–1.0 × the long leg; an inner fillet (0.3–1.0 × the thinner leg)
    on 60 % of the parts.
    """
    a = _u(rng, 150, 380)
    b = a * _u(rng, 0.35, 0.9)
    t1 = _u(rng, 12, 0.25 * b)
    t2 = _u(rng, 12, 0.25 * b)
    length = a * _u(rng, 0.3, 1.0)
    profile = unary_union([box(0, 0, a, t1), box(0, 0, t2, b)])
    fillet = 0.0
    if rng.random() < 0.6:
        fillet = min(t1, t2) * _u(rng, 0.3, 1.0)
        corner = box(t2, t1, t2 + fillet, t1 + fillet).difference(
            disc(t2 + fillet, t1 + fillet, fillet)
        )
        profile = unary_union([profile, corner])
    return _done(
        _profile_bar(profile, length),
        f"L profile, legs {a:.0f} × {t1:.0f} and {b:.0f} × {t2:.0f} µm, {length:.0f} µm long"
        + (f", inner fillet r {fillet:.0f} µm" if fillet else ""),
    )


def make_t_profile(rng: np.random.Generator) -> trimesh.Trimesh:
    """T profile bar: flange and web of their own thicknesses, web off-centre by up to 15 %.

    Flange 150–380 µm wide, 15 µm – 0.2 × flange thick; web 0.4–1.0 × flange tall and
    15 µm – 0.25 × flange thick; length 0.3–1.0 × flange.
    """
    f = _u(rng, 150, 380)
    tf = _u(rng, 15, 0.2 * f)
    hw = min(f * _u(rng, 0.4, 1.0), 390 - tf)
    tw = _u(rng, 15, 0.25 * f)
    offset = f * _u(rng, -0.15, 0.15)
    length = f * _u(rng, 0.3, 1.0)
    cx = f / 2 + offset
    profile = unary_union([box(0, hw, f, hw + tf), box(cx - tw / 2, 0, cx + tw / 2, hw + 1)])
    return _done(
        _profile_bar(profile, length),
        f"T profile, flange {f:.0f} × {tf:.0f} µm, web {hw:.0f} × {tw:.0f} µm "
        f"({offset:+.0f} µm off centre), {length:.0f} µm long",
    )


def make_u_profile(rng: np.random.Generator) -> trimesh.Trimesh:
    """U profile bar with walls of unequal height.

    Base 120–380 µm wide, 12–50 µm thick; walls 0.3–1.0 × base tall and 12–40 µm thick;
    length 0.3–1.0 × base.
    """
    base_w = _u(rng, 120, 380)
    tb = _u(rng, 12, 50)
    tw = _u(rng, 12, min(40, 0.2 * base_w))
    h1 = base_w * _u(rng, 0.3, 1.0)
    h2 = base_w * _u(rng, 0.3, 1.0)
    length = base_w * _u(rng, 0.3, 1.0)
    profile = unary_union(
        [box(0, 0, base_w, tb), box(0, 0, tw, max(h1, tb + 10)), box(base_w - tw, 0, base_w, h2)]
    )
    return _done(
        _profile_bar(profile, length),
        f"U profile, base {base_w:.0f} × {tb:.0f} µm, walls {h1:.0f}/{h2:.0f} µm tall, "
        f"{tw:.0f} µm thick, {length:.0f} µm long",
    )


def make_channel(rng: np.random.Generator) -> trimesh.Trimesh:
    """C channel with inward lips and a slot through its base (a concave bracket).

    Base 150–380 µm wide; flanges 0.3–0.7 × base tall; wall 12–40 µm; lips 0.15–0.35 ×
    half the base (leaving an opening of at least 20 µm); length 0.4–1.0 × base; the
    slot (a stadium 0.15–0.3 × the shorter side wide) runs along the channel's length.
    """
    base_w = _u(rng, 150, 380)
    h = base_w * _u(rng, 0.3, 0.7)
    t = _u(rng, 12, min(40, 0.25 * h))
    lip = min(base_w / 2 * _u(rng, 0.15, 0.35), (base_w - 2 * t - 20) / 2)
    length = base_w * _u(rng, 0.4, 1.0)
    profile = unary_union(
        [
            box(0, 0, base_w, t),
            box(0, 0, t, h),
            box(base_w - t, 0, base_w, h),
            box(0, h - t, t + lip, h),
            box(base_w - t - lip, h - t, base_w, h),
        ]
    )
    body = _profile_bar(profile, length)
    slot_w = min(base_w - 2 * t, length) * _u(rng, 0.15, 0.3)
    slot_l = length * _u(rng, 0.2, 0.6)
    sx = _u(rng, t + slot_w / 2 + MIN_WALL_UM, base_w - t - slot_w / 2 - MIN_WALL_UM)
    sz = _u(rng, slot_w / 2 + MIN_WALL_UM, length - slot_l - slot_w / 2 - MIN_WALL_UM)
    outline = _stadium(sx, sz, sx, sz + slot_l, slot_w)
    slot = prism_xz(list(outline.exterior.coords)[:-1], -1, t + 1)
    return _done(
        difference(body, slot),
        f"C channel {base_w:.0f} wide × {h:.0f} tall, wall {t:.0f} µm, lips {lip:.0f} µm, "
        f"{length:.0f} µm long, base slot {slot_l + slot_w:.0f} × {slot_w:.0f} µm",
    )


def make_angle_bracket(rng: np.random.Generator) -> trimesh.Trimesh:
    """Angle bracket: two perpendicular plates, 1–2 triangular gussets, a hole in each leg.

    Horizontal leg 150–380 µm long, vertical leg 0.5–1.0 × that, width 0.35–0.8 × the
    horizontal leg, plate thickness 12–40 µm; gussets (12 µm – the plate thickness thick,
    legs 0.25–0.5 × the shorter leg) in the inner corner, one off-centre or two at the
    edges; round holes beyond the gussets.
    """
    a = _u(rng, 150, 380)
    b = a * _u(rng, 0.5, 1.0)
    w = a * _u(rng, 0.35, 0.8)
    t = _u(rng, 12, 40)
    g = min(a, b) * _u(rng, 0.25, 0.5)
    tg = _u(rng, 12, max(12.0, t))
    horizontal = _block(0, 0, 0, a, w, t)
    vertical = _block(0, 0, 0, t, w, b)
    tri = [(t - 1, t - 1), (t + g, t - 1), (t - 1, t + g)]
    if rng.random() < 0.5:
        y = _u(rng, 0.25 * w, 0.75 * w - tg)
        gussets = [prism_xz(tri, y, y + tg)]
    else:
        gussets = [prism_xz(tri, 0, tg), prism_xz(tri, w - tg, w)]
    r1 = min(0.2 * w, (a - t - g) / 2 - MIN_WALL_UM) * _u(rng, 0.4, 0.9)
    r2 = min(0.2 * w, (b - t - g) / 2 - MIN_WALL_UM) * _u(rng, 0.4, 0.9)
    cutters = []
    if r1 >= 6:
        x = _u(rng, t + g + r1 + MIN_WALL_UM, a - r1 - MIN_WALL_UM)
        cutters.append(cylinder_z(x, w / 2, r1, -1, t + 1))
    if r2 >= 6:
        z = _u(rng, t + g + r2 + MIN_WALL_UM, b - r2 - MIN_WALL_UM)
        hole = cylinder_z(0.0, 0.0, r2, -1, t + 1)
        hole.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, [0, 1, 0]))
        hole.apply_translation([t, w / 2, z])
        cutters.append(hole)
    body = union(horizontal, vertical, *gussets)
    return _done(
        difference(body, *cutters) if cutters else body,
        f"angle bracket, legs {a:.0f} and {b:.0f} µm, {w:.0f} µm wide, plates {t:.0f} µm, "
        f"{_count(len(gussets), 'gusset')} {g:.0f} µm × {tg:.0f} µm, "
        f"{_count(len(cutters), 'hole')}",
    )


def make_wedge(rng: np.random.Generator) -> trimesh.Trimesh:
    """Wedge: a slanted top (8–40°) falling to a blunt edge of 10 µm or more.

    Length 150–380 µm, width 0.3–0.8 × length; thick end 0.15–0.5 × length tall with a
    flat top over 0–35 % of the length; the blunt tip 10 µm – 0.3 × the thick end; a
    vertical hole through the flat top when it is wide enough.
    """
    length = _u(rng, 150, 380)
    width = length * _u(rng, 0.3, 0.8)
    height = length * _u(rng, 0.15, 0.5)
    tip = _u(rng, MIN_WALL_UM, max(MIN_WALL_UM, 0.3 * height))
    flat = length * _u(rng, 0.0, 0.35)
    body = prism_xz([(0, 0), (length, 0), (length, tip), (flat, height), (0, height)], 0, width)
    angle = math.degrees(math.atan2(height - tip, length - flat))
    r = min(0.25 * width, 0.3 * flat) * _u(rng, 0.5, 1.0)
    if r >= 8 and flat >= 2 * r + 2 * MIN_WALL_UM:
        x = _u(rng, r + MIN_WALL_UM, flat - r - MIN_WALL_UM)
        body = difference(body, cylinder_z(x, width / 2, r, -1, height + 1))
        hole = f", hole Ø{2 * r:.0f} µm"
    else:
        hole = ""
    return _done(
        body,
        f"wedge {_fmt(length, width, height)} µm, {angle:.0f}° slope to a {tip:.0f} µm edge" + hole,
    )


def make_cross(rng: np.random.Generator) -> trimesh.Trimesh:
    """Plus-shaped plate with arms of unequal length and width, maybe a centre hole.

    One bar 150–380 µm long (the span), crossed at 0.3–0.7 of its length by a bar 0.6–1.0 ×
    as long, itself crossed at 0.35–0.65 of its length; arm widths 30 µm – 0.22 × span;
    thickness 15 µm – 0.3 × span (at most 100 µm); a centre hole on half the parts.
    """
    span = _u(rng, 150, 380)
    a1 = span * _u(rng, 0.3, 0.7)
    a2 = span - a1
    cross_bar = span * _u(rng, 0.6, 1.0)
    b1 = cross_bar * _u(rng, 0.35, 0.65)
    b2 = cross_bar - b1
    # Widths ≤ 0.22 span: every arm sticks out ≥ 0.1 span beyond the other bar.
    w1 = _u(rng, 30, 0.22 * span)
    w2 = _u(rng, 30, 0.22 * span)
    t = _u(rng, 15, min(100, 0.3 * span))
    plan = unary_union([box(-a1, -w1 / 2, a2, w1 / 2), box(-w2 / 2, -b1, w2 / 2, b2)])
    hole_r = (min(w1, w2) / 2 - MIN_WALL_UM) * _u(rng, 0.3, 0.8)
    with_hole = rng.random() < 0.5 and hole_r >= 6
    if with_hole:
        plan = plan.difference(disc(0, 0, hole_r))
    return _done(
        extrude(plan, 0, t),
        f"cross, arms {a1:.0f}/{a2:.0f} × {w1:.0f} and {b1:.0f}/{b2:.0f} × {w2:.0f} µm, "
        f"{t:.0f} µm thick" + (f", centre hole Ø{2 * hole_r:.0f} µm" if with_hole else ""),
    )


# ---------------------------------------------------------------------------------------
# Plates and foils


def _corner_cuts(rng: np.random.Generator, outline: Polygon, size: float) -> tuple[Polygon, str]:
    """Chamfer or round 1–2 random corners of a rectangle (``size`` ≈ cut length [µm])."""
    x0, y0, x1, y1 = outline.bounds
    corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
    picked = rng.choice(4, size=int(rng.integers(1, 3)), replace=False)
    kinds = []
    for k in picked:
        cx, cy = corners[int(k)]
        c = size * _u(rng, 0.5, 1.0)
        sx = 1.0 if cx == x0 else -1.0
        sy = 1.0 if cy == y0 else -1.0
        # Cutters reach 1 µm beyond the rectangle, so no sliver of its edge is left.
        if rng.random() < 0.5:
            cut = Polygon(
                [(cx + sx * (c + 1), cy - sy), (cx - sx, cy - sy), (cx - sx, cy + sy * (c + 1))]
            )
            kinds.append("chamfered")
        else:
            square = box(
                min(cx - sx, cx + sx * c),
                min(cy - sy, cy + sy * c),
                max(cx - sx, cx + sx * c),
                max(cy - sy, cy + sy * c),
            )
            cut = square.difference(disc(cx + sx * c, cy + sy * c, c))
            kinds.append("rounded")
        outline = outline.difference(cut)
    return outline, "/".join(kinds) + (" corner" if len(kinds) == 1 else " corners")


def make_thin_plate(rng: np.random.Generator) -> trimesh.Trimesh:
    """Foil of 10 µm, the thinnest part a lab handles, with 1–2 cut corners.

    200–380 µm long, 0.4–0.85 × as wide, exactly 10 µm thick (e.g. a 300 × 200 × 10 µm
    silicon or metal foil piece); corners chamfered or rounded by 0.05–0.2 × the width.
    """
    length = _u(rng, 200, 380)
    width = length * _u(rng, 0.4, 0.85)
    outline, cuts = _corner_cuts(rng, box(0, 0, length, width), width * _u(rng, 0.1, 0.4))
    return _done(
        extrude(outline, 0, MIN_WALL_UM),
        f"foil {_fmt(length, width, MIN_WALL_UM)} µm, {cuts}",
    )


def make_pierced_plate(rng: np.random.Generator) -> trimesh.Trimesh:
    """Thin plate (15–30 µm) with 1–3 round holes, a rounded end on half the parts.

    150–360 µm long, 0.5–1.0 × as wide; holes of radius 0.08–0.2 × the width at least
    10 µm (or 8 % of the width) from the edges and from each other.
    """
    length = _u(rng, 150, 360)
    width = length * _u(rng, 0.5, 1.0)
    t = _u(rng, 15, 30)
    outline = box(0, 0, length - width / 2, width)
    rounded = rng.random() < 0.5
    outline = unary_union(
        [outline, disc(length - width / 2, width / 2, width / 2)]
        if rounded
        else [box(0, 0, length, width)]
    )
    radii = [width * _u(rng, 0.08, 0.2) for _ in range(int(rng.integers(1, 4)))]
    discs = _place_discs(rng, outline, radii, max(MIN_WALL_UM, 0.08 * width))
    return _done(
        extrude(outline.difference(_holes(discs)), 0, t),
        f"plate {_fmt(length, width, t)} µm"
        + (", rounded end" if rounded else "")
        + f", {_count(len(discs), 'hole')} Ø{'/'.join(f'{2 * r:.0f}' for *_, r in discs)} µm",
    )


# ---------------------------------------------------------------------------------------
# Thin and slender parts, scans: what micro-assembly handles most (docs/reach-corpus.md)


def make_mems_plate(rng: np.random.Generator) -> trimesh.Trimesh:
    """MEMS die or shim: a plate 8–30 µm thick, 100–500 µm across, with holes, slots and
    a pocket.

    Largest side 100–500 µm, the other 0.35–1.0 × as wide; 0–3 round holes (radius
    0.05–0.15 × the width, ≥ 5 µm), 0–2 through slots (stadiums 0.15–0.4 × the length
    long, 0.05–0.12 × the width wide, ≥ 8 µm), and on half the plates thicker than 12 µm
    a rectangular pocket from the top leaving a floor of 0.35–0.6 × the thickness
    (≥ 4 µm); features at least 8 µm from the edges and from each other.
    """
    length = _u(rng, 100, 500)
    width = length * _u(rng, 0.35, 1.0)
    t = _u(rng, 8, 30)
    gap = max(8.0, 0.05 * width)
    outline = box(0, 0, length, width)
    cuts = []
    what = [f"plate {_fmt(length, width)} × {t:.1f} µm"]
    pocket = t > 12 and rng.random() < 0.5
    taken = Polygon()
    if pocket:
        pw, ph = length * _u(rng, 0.2, 0.45), width * _u(rng, 0.2, 0.45)
        px = _u(rng, gap, length - gap - pw)
        py = _u(rng, gap, width - gap - ph)
        floor = max(4.0, t * _u(rng, 0.35, 0.6))
        sides = int(rng.choice([4, 8]))
        rect = box(px, py, px + pw, py + ph)
        if sides == 8:  # an octagonal pocket: the rectangle with its corners cut
            c = 0.25 * min(pw, ph)
            rect = rect.difference(
                unary_union(
                    [
                        Polygon([(x0, y0), (x0 + dx * c, y0), (x0, y0 + dy * c)])
                        for x0, y0, dx, dy in (
                            (px, py, 1, 1),
                            (px + pw, py, -1, 1),
                            (px, py + ph, 1, -1),
                            (px + pw, py + ph, -1, -1),
                        )
                    ]
                )
            )
        cuts.append(extrude(rect, floor, t + 1))
        taken = rect.buffer(gap)
        what.append(
            f"{'octagonal' if sides == 8 else 'rectangular'} pocket {pw:.0f} × {ph:.0f} µm, "
            f"floor {floor:.1f} µm"
        )
    n_slots = int(rng.integers(0, 3))
    slots = []
    for _ in range(n_slots):
        sl = length * _u(rng, 0.15, 0.4)
        sw = max(8.0, width * _u(rng, 0.05, 0.12))
        for _try in range(20):
            x0 = _u(rng, gap + sw / 2, length - gap - sw / 2 - sl)
            y0 = _u(rng, gap + sw / 2, width - gap - sw / 2)
            slot = _stadium(x0, y0, x0 + sl, y0, sw)
            if not slot.buffer(gap).intersects(taken):
                slots.append(slot)
                taken = unary_union([taken, slot.buffer(gap)])
                break
    free = outline.buffer(-gap).difference(taken)
    radii = [max(5.0, width * _u(rng, 0.05, 0.15)) for _ in range(int(rng.integers(0, 4)))]
    discs = _place_discs(rng, free, radii, gap) if radii and not free.is_empty else []
    through = unary_union([*slots, _holes(discs)]) if (slots or discs) else None
    plate = outline.difference(through) if through is not None else outline
    body = extrude(plate, 0, t)
    if cuts:
        body = difference(body, *cuts)
    if discs:
        what.append(
            f"{_count(len(discs), 'hole')} Ø{'/'.join(f'{2 * r:.0f}' for *_, r in discs)} µm"
        )
    if slots:
        what.append(_count(len(slots), "slot"))
    return _done(body, ", ".join(what))


def make_thin_gear(rng: np.random.Generator) -> trimesh.Trimesh:
    """Micro-gear cut from a foil: involute spur gear 8–30 µm thick with a bore.

    Tip diameter 100–400 µm, 8–40 teeth (module ≥ 8 µm), bore radius 0.15–0.4 × the root
    radius (≥ 8 µm); on half the gears 3–6 lightening holes between bore and root.
    """
    diameter = _u(rng, 100, 400)
    teeth = int(rng.integers(8, min(40, int(diameter / 8.0) - 2) + 1))
    module = diameter / (teeth + 2)
    outline = _gear_outline(teeth, module)
    root = module * teeth / 2 - 1.25 * module
    t = _u(rng, 8, 30)
    bore = max(8.0, root * _u(rng, 0.15, 0.4))
    cut = disc(0, 0, bore)
    holes = 0
    ring_in, ring_out = bore + 8.0, root - 8.0
    if rng.random() < 0.5 and ring_out - ring_in > 16.0:
        holes = int(rng.integers(3, 7))
        rh = min(
            (ring_out - ring_in) / 2 - 1.0, 0.8 * math.pi * (ring_in + ring_out) / 2 / holes / 2
        )
        rc = (ring_in + ring_out) / 2
        if rh >= 5.0:
            cut = unary_union(
                [cut]
                + [
                    disc(rc * math.cos(a), rc * math.sin(a), rh)
                    for a in np.arange(holes) * 2 * math.pi / holes
                ]
            )
        else:
            holes = 0
    return _done(
        extrude(outline.difference(cut), 0, t),
        f"thin gear, {teeth} teeth, module {module:.1f} µm, Ø{diameter:.0f} × {t:.1f} µm, "
        f"bore Ø{2 * bore:.0f} µm" + (f", {holes} lightening holes" if holes else ""),
    )


def make_pin(rng: np.random.Generator) -> trimesh.Trimesh:
    """Pin, shaft or tube with length / diameter 5–20.

    Length 100–400 µm, diameter length / (5–20) (≥ 10 µm); a tube (bore 0.3–0.6 × the
    radius, wall ≥ 4 µm) on a third of the parts, a head (1.4–2 × the diameter, 0.05–0.15
    × the length) on another third.
    """
    length = _u(rng, 100, 400)
    d = max(10.0, length / _u(rng, 5, 20))
    r = d / 2
    kind = int(rng.integers(3))
    body = cylinder_z(0, 0, r, 0, length)
    what = f"pin Ø{d:.1f} × {length:.0f} µm (L/D {length / d:.1f})"
    if kind == 1 and r * 0.4 >= 4.0:
        br = min(r - 4.0, r * _u(rng, 0.3, 0.6))
        body = difference(body, cylinder_z(0, 0, br, -1, length + 1))
        what = f"tube Ø{d:.1f}/{2 * br:.1f} × {length:.0f} µm (L/D {length / d:.1f})"
    elif kind == 2:
        hr = r * _u(rng, 1.4, 2.0)
        hl = max(8.0, length * _u(rng, 0.05, 0.15))
        body = union(body, cylinder_z(0, 0, hr, length - hl, length))
        what += f", head Ø{2 * hr:.0f} × {hl:.0f} µm"
    return _done(body, what)


def make_spring(rng: np.random.Generator) -> trimesh.Trimesh:
    """Flat spring or clip cut from a sheet: a meander (flexure) or a U clip.

    Strip 10–30 µm wide, sheet 8–30 µm thick; a meander of 1–5 turns at a pitch of
    2.2–4 strip widths (up to 400 µm long) with end pads, or a U clip (legs 100–400 µm,
    opening 0.2–0.6 × the legs) with barbs.
    """
    w = _u(rng, 10, 30)
    t = _u(rng, 8, 30)
    if rng.random() < 0.6:
        turns = int(rng.integers(2, 6))
        # Gaps between the strips at least 1.2 × the strip: a spring, not a blob.
        pitch = w * _u(rng, 2.2, 4.0)
        turns = max(1, min(turns, int((390 - 6 * w) / (2 * pitch))))  # pads included
        length = 2 * turns * pitch + 2 * w
        amp = max(3 * w, _u(rng, 0.2, 0.6) * length)
        pts = [(0.0, 0.0)]
        for i in range(2 * turns):
            y = amp if i % 2 == 0 else 0.0
            pts += [(pts[-1][0], y), (pts[-1][0] + pitch, y)]
        pts.append((pts[-1][0], 0.0))
        strip = LineString(pts).buffer(w / 2, cap_style="flat", join_style="mitre")
        pad = 2.0 * w
        pads = [
            box(-pad, -pad / 2, 0.0 + w / 2, pad / 2),
            box(pts[-1][0] - w / 2, -pad / 2, pts[-1][0] + pad, pad / 2),
        ]
        outline = unary_union([strip, *pads])
        what = (
            f"meander spring, {turns} turns, {length:.0f} × {amp:.0f} µm, "
            f"strip {w:.0f} µm × {t:.1f} µm"
        )
    else:
        leg = _u(rng, 100, 400)
        opening = leg * _u(rng, 0.2, 0.6)
        pts = [(leg, 0.0), (0.0, 0.0), (0.0, opening), (leg, opening)]
        strip = LineString(pts).buffer(w / 2, cap_style="flat", join_style="round")
        barb = min(opening / 2 - w, 2.0 * w)
        barbs = (
            [
                Polygon([(leg, w / 2), (leg - 2 * w, w / 2), (leg - w / 2, w / 2 + barb)]),
                Polygon(
                    [
                        (leg, opening - w / 2),
                        (leg - 2 * w, opening - w / 2),
                        (leg - w / 2, opening - w / 2 - barb),
                    ]
                ),
            ]
            if barb > 4.0
            else []
        )
        outline = unary_union([strip, *barbs])
        what = f"U clip, legs {leg:.0f} µm, opening {opening:.0f} µm, strip {w:.0f} µm × {t:.1f} µm"
    return _done(extrude(outline, 0, t), what)


def _done_open(mesh: trimesh.Trimesh, description: str) -> trimesh.Trimesh:
    """Finish an open (scan-like) mesh: float32 vertices as the PLY stores them."""
    out = trimesh.Trimesh(
        np.asarray(mesh.vertices, dtype=np.float32).astype(np.float64),
        np.asarray(mesh.faces),
        process=False,
    )
    out.metadata["description"] = description
    return out


def make_scan(rng: np.random.Generator) -> trimesh.Trimesh:
    """A reconstructed (scanned) figure: an organic blob with holes, noise and a fin.

    2–4 overlapping ellipsoids (semi-axes 30–150 µm) united into a figure 150–400 µm
    long, tessellated to edges of about 1/25 of its size; 1–3 holes where the scanner saw
    nothing (caps of 0.1–0.3 × the size), Gaussian noise of σ = 0.02–0.1 µm on every
    vertex, and on half the scans a non-manifold fin (one stray triangle on an edge).
    Not watertight: the loader closes it (docs/objects-and-contacts.md, "Open meshes").
    """
    blobs = []
    n = int(rng.integers(2, 5))
    for i in range(n):
        e = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
        e.apply_scale(rng.uniform(30, 150, 3))
        e.apply_transform(trimesh.transformations.random_rotation_matrix(rng.random(3)))
        e.apply_translation(rng.uniform(-60, 60, 3) if i else np.zeros(3))
        blobs.append(e)
    body = union(*blobs)
    size = float(np.max(body.extents))
    scale = _u(rng, 150, 400) / size
    body.apply_scale(scale)
    size *= scale
    body = body.subdivide_to_size(size / 25.0, max_iter=8)
    vertices = np.asarray(body.vertices).copy()
    faces = np.asarray(body.faces)
    sigma = _u(rng, 0.02, 0.1)
    vertices += rng.normal(0.0, sigma, vertices.shape)
    keep = np.ones(len(faces), dtype=bool)
    centres = vertices[faces].mean(axis=1)
    n_holes = int(rng.integers(1, 4))
    for _ in range(n_holes):
        c = centres[int(rng.integers(len(centres)))]
        keep &= np.linalg.norm(centres - c, axis=1) > size * _u(rng, 0.05, 0.15)
    faces = faces[keep]
    fin = rng.random() < 0.5
    if fin:
        a, b = faces[int(rng.integers(len(faces)))][:2]
        tip = (vertices[a] + vertices[b]) / 2 + rng.normal(0, 1, 3) * 0.05 * size
        vertices = np.vstack([vertices, tip])
        faces = np.vstack([faces, [[a, b, len(vertices) - 1]]])
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    mesh.remove_unreferenced_vertices()
    return _done_open(
        mesh,
        f"scanned figure, {n} lobes, {_fmt(*mesh.extents)} µm, {_count(n_holes, 'hole')}, "
        f"noise σ {sigma:.2f} µm" + (", a non-manifold fin" if fin else ""),
    )


# ---------------------------------------------------------------------------------------
# Round parts


def _involute(alpha: np.ndarray) -> np.ndarray:
    return np.tan(alpha) - alpha


def _gear_outline(teeth: int, module: float, pressure: float = math.radians(20.0)) -> Polygon:
    """Spur gear outline: involute flanks (polygons), addendum trimmed for a ≥ 10 µm tip.

    Pitch radius ``module · teeth / 2``, dedendum 1.25 module; the addendum (1 module) is
    shortened where the involute flanks would meet in a tip narrower than
    ``max(10 µm, 0.25 module)`` (small modules and few teeth give pointed teeth).
    """
    rp = module * teeth / 2.0
    rb = rp * math.cos(pressure)
    rf = rp - 1.25 * module
    half_pitch = math.pi / (2.0 * teeth)  # half the tooth angle at the pitch circle

    def half_angle(r: np.ndarray) -> np.ndarray:
        alpha_r = np.arccos(np.clip(rb / np.maximum(r, rb), -1.0, 1.0))
        return half_pitch + _involute(pressure) - _involute(alpha_r)

    min_tip = max(MIN_WALL_UM, 0.25 * module)
    ra = rp + module
    while 2.0 * ra * float(half_angle(np.array([ra]))[0]) < min_tip:
        ra -= 0.02 * module
    r = np.linspace(max(rb, rf + 0.1 * module), ra, 7)
    psi = half_angle(r)
    tip = np.linspace(psi[-1], -psi[-1], 3)[1:-1]
    # One tooth, counter-clockwise: up the right flank (−ψ), across the tip, down the left.
    angles = np.concatenate([[-psi[0]], -psi, tip, psi[::-1], [psi[0]]])
    base = rf - 0.5 * module  # below the root circle, so the tooth overlaps the disc
    radii = np.concatenate([[base], r, np.full(len(tip), ra), r[::-1], [base]])
    tooth = Polygon(np.column_stack([radii * np.cos(angles), radii * np.sin(angles)]))
    teeth_polys = [affinity.rotate(tooth, 360.0 * k / teeth, origin=(0, 0)) for k in range(teeth)]
    return unary_union([disc(0, 0, rf), *teeth_polys])


def make_gear(rng: np.random.Generator) -> trimesh.Trimesh:
    """Spur gear with 8–30 involute teeth, a bore and, on half the parts, a hub.

    Tip diameter 140–380 µm, module ≥ 10 µm (the addendum is trimmed so that teeth stay
    ≥ 10 µm wide at the tip),
    face width 0.12–0.45 × diameter (≥ 15 µm), bore radius 0.2–0.45 × the root radius
    (≥ 10 µm)
    with a keyway on half the parts; the hub (radius 12 µm beyond the keyway or bore –
    0.6 × root radius, 0.3–0.8 × the face width long) on one side.
    """
    diameter = _u(rng, 140, 380)
    teeth = int(rng.integers(8, min(30, int(diameter / 10.0) - 2) + 1))
    module = diameter / (teeth + 2)
    outline = _gear_outline(teeth, module)
    root = module * teeth / 2 - 1.25 * module
    face = max(15.0, diameter * _u(rng, 0.12, 0.45))
    bore = max(MIN_WALL_UM, root * _u(rng, 0.2, 0.45))
    cut = disc(0, 0, bore)
    keyway = rng.random() < 0.5
    reach = bore  # how far the bore (with its keyway) reaches from the axis
    if keyway:
        key_w = bore * _u(rng, 0.4, 0.7)
        reach = bore + key_w / 2
        cut = unary_union([cut, box(-key_w / 2, 0, key_w / 2, reach)])
    parts = [extrude(outline, 0, face)]
    hub = rng.random() < 0.5 and 0.6 * root > reach + 12
    if hub:
        hub_r = _u(rng, reach + 12, 0.6 * root)
        hub_l = face * _u(rng, 0.3, 0.8)
        parts.append(cylinder_z(0, 0, hub_r, face - 1, face + hub_l))
    top = face + (hub_l if hub else 0.0)
    gear = difference(union(*parts), extrude(cut, -1, top + 1))
    return _done(
        gear,
        f"spur gear, {teeth} teeth, module {module:.1f} µm, Ø{diameter:.0f} × {face:.0f} µm, "
        f"bore Ø{2 * bore:.0f} µm"
        + (" with keyway" if keyway else "")
        + (f", hub Ø{2 * hub_r:.0f} × {hub_l:.0f} µm" if hub else ""),
    )


def make_shaft(rng: np.random.Generator) -> trimesh.Trimesh:
    """Shaft with one or two flats (D or double-D cut) and, on 60 % of parts, a groove.

    Length 200–390 µm, radius 0.07–0.18 × length (≥ 14 µm); a flat 0.15–0.35 × radius
    deep over 0.3–0.85 of the length from one end, or over all of it; a second flat (on
    half the parts) opposite or at 90°; the groove 0.03–0.08 × length wide (≥ 10 µm) and
    0.1–0.25 × radius deep, at least 10 µm from where the flats begin.
    """
    length = _u(rng, 200, 390)
    r = max(14.0, length * _u(rng, 0.07, 0.18))
    shaft = cylinder_z(0, 0, r, 0, length)
    cutters = []
    n_flats = int(rng.integers(1, 3))
    flat_l = length * _u(rng, 0.3, 1.0)
    if flat_l > 0.85 * length:
        flat_l = length  # a flat ending a few µm short of the end would leave a thin collar
    flat_z = length - flat_l  # where the flats begin
    second = float(rng.choice([math.pi / 2, math.pi]))
    depths = []
    for k in range(n_flats):
        depth = r * _u(rng, 0.15, 0.35)
        depths.append(depth)
        z0 = flat_z - 1 if flat_z == 0 else flat_z  # a full-length flat runs out of both ends
        cutter = _block(r - depth, -2 * r, z0, 2 * r, 2 * r, length + 1)
        cutters.append(_rotated(cutter, k * second, [0, 0, 1]))
    groove = rng.random() < 0.6
    if groove:
        gw = max(MIN_WALL_UM, length * _u(rng, 0.03, 0.08))
        gd = r * _u(rng, 0.1, 0.25)
        gz = _u(rng, 0.15 * length, 0.85 * length - gw)
        if flat_z > 0 and flat_z - gw - MIN_WALL_UM < gz < flat_z + MIN_WALL_UM:
            # Not across the flats' start: the step there and the groove would leave a
            # ledge thinner than 10 µm.
            gz = (
                flat_z + MIN_WALL_UM
                if flat_z + MIN_WALL_UM + gw <= 0.9 * length
                else (flat_z - gw - MIN_WALL_UM)
            )
        ring = disc(0, 0, 2 * r).difference(disc(0, 0, r - gd))
        cutters.append(extrude(ring, gz, gz + gw))
    flats = "one flat" if n_flats == 1 else f"two flats at {math.degrees(second):.0f}°"
    return _done(
        difference(shaft, *cutters),
        f"shaft Ø{2 * r:.0f} × {length:.0f} µm, {flats} "
        f"({'/'.join(f'{d:.0f}' for d in depths)} µm deep, {flat_l:.0f} µm long)"
        + (f", groove {gw:.0f} × {gd:.0f} µm" if groove else ""),
    )


def make_stepped_cylinder(rng: np.random.Generator) -> trimesh.Trimesh:
    """Coaxial stack of 2–4 cylinders of different radii, a through-bore on 40 % of parts.

    Total length 150–390 µm, every section ≥ 15 µm long; radii 15 µm – 0.5 × the largest
    diameter (60–190 µm), neighbours differing by at least 10 µm; the bore ≥ 10 µm
    inside the thinnest section.
    """
    n = int(rng.integers(2, 5))
    length = _u(rng, 150, 390)
    r_max = _u(rng, 30, 190)
    shares = rng.uniform(0.3, 1.0, n)
    lengths = np.maximum(15.0, shares / shares.sum() * length)
    radii = [r_max * _u(rng, 0.3, 1.0) for _ in range(n)]
    radii[int(rng.integers(n))] = r_max
    for i in range(1, n):
        if abs(radii[i] - radii[i - 1]) < 10.0:
            radii[i] = radii[i - 1] + 10.0 if radii[i - 1] + 10.0 <= r_max else radii[i - 1] - 10.0
    radii = [max(15.0, r) for r in radii]
    z = np.concatenate([[0.0], np.cumsum(lengths)])
    sections = [cylinder_z(0, 0, r, z[i] - (1 if i else 0), z[i + 1]) for i, r in enumerate(radii)]
    body = union(*sections)
    bore_r = (min(radii) - MIN_WALL_UM) * _u(rng, 0.2, 0.6)
    bored = rng.random() < 0.4 and bore_r >= 5
    if bored:
        body = difference(body, cylinder_z(0, 0, bore_r, -1, z[-1] + 1))
    return _done(
        body,
        f"stepped cylinder, {n} sections Ø{'/'.join(f'{2 * r:.0f}' for r in radii)} × "
        f"{'/'.join(f'{lk:.0f}' for lk in lengths)} µm"
        + (f", bore Ø{2 * bore_r:.0f} µm" if bored else ""),
    )


def make_ring(rng: np.random.Generator) -> trimesh.Trimesh:
    """Ring: a closed ring with a rim notch, or a split (C) ring.

    Outer radius 60–190 µm, wall 12 µm – 0.35 × outer radius, height 15 µm – 1.2 × outer
    radius; half the rings are split by a 10 µm – 0.4 × radius gap, the others have a
    rectangular notch in the rim.
    """
    ro = _u(rng, 60, 190)
    wall = _u(rng, 12, 0.35 * ro)
    h = min(390.0, _u(rng, 15, 1.2 * ro))
    annulus = disc(0, 0, ro).difference(disc(0, 0, ro - wall))
    split = rng.random() < 0.5
    if split:
        gap = _u(rng, MIN_WALL_UM, 0.4 * ro)
        annulus = annulus.difference(box(0, -gap / 2, ro + 1, gap / 2))
        body = extrude(annulus, 0, h)
        what = f"split ring, gap {gap:.0f} µm"
    else:
        body = extrude(annulus, 0, h)
        nw = _u(rng, 0.15, 0.4) * ro
        nd = min(h - MIN_WALL_UM, h * _u(rng, 0.2, 0.5))
        angle = _u(rng, 0, 2 * math.pi)
        # From the axis outwards, so the notch cuts the whole wall, inner arc included.
        notch = _block(0, -nw / 2, h - nd, ro + 1, nw / 2, h + 1)
        body = difference(body, _rotated(notch, angle, [0, 0, 1]))
        what = f"ring with a {nw:.0f} × {nd:.0f} µm rim notch"
    return _done(body, f"{what}, Ø{2 * ro:.0f} × {h:.0f} µm, wall {wall:.0f} µm")


def make_hex_nut(rng: np.random.Generator) -> trimesh.Trimesh:
    """Hexagon nut: 30° chamfer on one or both ends, a bore, a washer collar on 40 % of parts.

    Across flats 140–330 µm, height 0.3–0.9 × across flats, bore radius 0.2–0.32 ×
    across flats; the collar (radius 0.45–0.5 × across flats, 0.1–0.25 × height) below.
    """
    s = _u(rng, 140, 330)
    h = s * _u(rng, 0.3, 0.9)
    bore = s * _u(rng, 0.2, 0.32)
    rc = s / math.sqrt(3.0)  # across-corners radius
    corners = np.arange(6) * math.pi / 3
    hexagon = Polygon(np.column_stack([rc * np.cos(corners), rc * np.sin(corners)]))
    body = extrude(hexagon, 0, h)
    both = rng.random() < 0.5
    # The chamfer cone meets the end face on a circle just inside the flats, at 30°.
    r_top = 0.5 * s * _u(rng, 0.9, 0.97)
    tan30 = math.tan(math.radians(30.0))
    cone_h = h + r_top * tan30 + 1.0  # apex above the end face, base 1 µm beyond the other
    for top in (True, False) if both else (True,):
        cone = trimesh.creation.cone(radius=cone_h / tan30, height=cone_h, sections=64)
        if top:
            cone.apply_translation([0, 0, -1.0])
        else:
            cone.apply_transform(trimesh.transformations.rotation_matrix(math.pi, [1, 0, 0]))
            cone.apply_translation([0, 0, h + 1.0])
        body = intersection(body, cone)
    parts = [body]
    collar = rng.random() < 0.4
    if collar:
        c_r = s * _u(rng, 0.45, 0.5)
        c_h = h * _u(rng, 0.1, 0.25)
        parts.append(cylinder_z(0, 0, c_r, -c_h, 1))
    nut = difference(union(*parts) if collar else body, cylinder_z(0, 0, bore, -h, 2 * h))
    return _done(
        nut,
        f"hex nut, {s:.0f} µm across flats × {h:.0f} µm, bore Ø{2 * bore:.0f} µm, "
        f"chamfered {'both ends' if both else 'one end'}"
        + (f", collar Ø{2 * c_r:.0f} × {c_h:.0f} µm" if collar else ""),
    )


def make_sensor_package(rng: np.random.Generator) -> trimesh.Trimesh:
    """Sensor package: a flat box with 2 rows of 2–5 cylindrical pins below, a pin-1 mark.

    Body 150–330 µm long, 0.4–0.8 × as wide, 25 µm – 0.35 × length tall; pins of radius
    8–14 µm, 0.4–1.2 × the body height long, in two rows along the long sides (pitch ≥
    pin diameter + 10 µm); a shallow round pocket on top marks pin 1.
    """
    length = _u(rng, 150, 330)
    width = length * _u(rng, 0.4, 0.8)
    height = _u(rng, 25, 0.35 * length)
    rp = _u(rng, 8, 14)
    lp = max(15.0, height * _u(rng, 0.4, 1.2))
    margin = rp + _u(rng, MIN_WALL_UM, 0.12 * length)
    k_max = max(2, int((length - 2 * margin) / (2 * rp + MIN_WALL_UM)) + 1)
    k = int(rng.integers(2, min(5, k_max) + 1))
    inset = rp + _u(rng, MIN_WALL_UM, max(MIN_WALL_UM, 0.25 * width - rp))
    xs = np.linspace(margin, length - margin, k)
    pins = [cylinder_z(float(x), y, rp, -lp, 1.0) for x in xs for y in (inset, width - inset)]
    body = union(_block(0, 0, 0, length, width, height), *pins)
    mark_r = _u(rng, 8, 15)
    mark_d = min(_u(rng, 4, 10), height - MIN_WALL_UM)
    mark_x = mark_r + MIN_WALL_UM + _u(rng, 0, 0.1 * length)
    mark_y = mark_r + MIN_WALL_UM + _u(rng, 0, 0.1 * width)
    mark = cylinder_z(mark_x, mark_y, mark_r, height - mark_d, height + 1)
    return _done(
        difference(body, mark),
        f"sensor package {_fmt(length, width, height)} µm, {2 * k} pins Ø{2 * rp:.0f} × "
        f"{lp:.0f} µm at {xs[1] - xs[0]:.0f} µm pitch, pin-1 mark",
    )


# ---------------------------------------------------------------------------------------
# The corpus

#: Part families: name → (generator, what the family stands for). The order is the
#: corpus order (tables, contact sheet); seeding does not depend on it.
FAMILIES: dict[str, tuple[Callable[[np.random.Generator], trimesh.Trimesh], str]] = {
    "block": (make_block, "machined block with through-holes and a slot"),
    "step_block": (make_step_block, "stepped block with a keyway and a blind hole"),
    "l_profile": (make_l_profile, "angle (L) profile cut to length"),
    "t_profile": (make_t_profile, "T profile cut to length"),
    "u_profile": (make_u_profile, "U profile with unequal walls"),
    "channel": (make_channel, "C channel with lips and a base slot (concave bracket)"),
    "angle_bracket": (make_angle_bracket, "angle bracket with gussets and holes"),
    "wedge": (make_wedge, "wedge / ramp with a blunt 10 µm+ edge"),
    "cross": (make_cross, "plus-shaped plate (cross-shaped flexure, spacer)"),
    "thin_plate": (make_thin_plate, "10 µm foil with cut corners"),
    "pierced_plate": (make_pierced_plate, "15–30 µm plate with holes"),
    "gear": (make_gear, "spur gear with involute teeth, bore, hub"),
    "shaft": (make_shaft, "shaft with flats (D-cut) and a groove"),
    "stepped_cylinder": (make_stepped_cylinder, "stepped pin / spindle"),
    "ring": (make_ring, "ring or split ring (spacer, snap ring)"),
    "hex_nut": (make_hex_nut, "chamfered hex nut, maybe with a collar"),
    "sensor_package": (make_sensor_package, "packaged sensor die with pins"),
    "mems_plate": (make_mems_plate, "MEMS die or shim, 8–30 µm, with holes, slots, a pocket"),
    "thin_gear": (make_thin_gear, "micro-gear cut from a 8–30 µm foil"),
    "pin": (make_pin, "pin, shaft or tube, length/diameter 5–20"),
    "spring": (make_spring, "flat meander spring or U clip from a sheet"),
    "scan": (make_scan, "scanned figure: holes, noise, a non-manifold fin (open mesh)"),
}

#: Families that the thin-and-slender table of the reach benchmark reports apart.
THIN_FAMILIES = ("thin_plate", "pierced_plate", "mems_plate", "thin_gear", "pin", "spring")

#: Per-family exceptions to :data:`SIZE_RANGE_UM` and :data:`MIN_WALL_UM`: MEMS plates
#: reach 500 µm and their pocket floors 4 µm; foils and strips are 8 µm thin.
FAMILY_SIZE_RANGE_UM = {"mems_plate": (100.0, 500.0)}
FAMILY_MIN_WALL_UM = {"mems_plate": 4.0, "thin_gear": 8.0, "spring": 8.0, "pin": 4.0}

#: Families whose meshes are open on purpose (scan-like).
OPEN_FAMILIES = ("scan",)


@dataclass(frozen=True, eq=False)
class Part:
    """One generated part of the reach corpus.

    Attributes
    ----------
    name : str
        ``family`` for seed 0, ``"<family>-s<seed>"`` otherwise (file stem, object name).
    family : str
        Key of :data:`FAMILIES`.
    seed : int
        Corpus seed the part was drawn for.
    mesh : trimesh.Trimesh
        Closed, outward, watertight mesh in the generator's coordinates [µm], vertices
        exactly representable in float32 (as the PLY file stores them); read-only arrays.
    description : str
        What the part is, with its drawn dimensions.
    """

    name: str
    family: str
    seed: int
    mesh: trimesh.Trimesh
    description: str

    @property
    def extent(self) -> np.ndarray:
        """Sides of the axis-aligned bounding box, shape (3,) [µm]."""
        return np.asarray(self.mesh.extents, dtype=np.float64)

    @property
    def size(self) -> float:
        """Largest extent [µm]."""
        return float(np.max(self.extent))

    @property
    def volume(self) -> float:
        """Enclosed volume [µm³]."""
        return float(self.mesh.volume)

    @property
    def summary(self) -> str:
        """What the family stands for (one line, as in docs/reach-corpus.md)."""
        return FAMILIES[self.family][1]

    def ply_bytes(self) -> bytes:
        """The mesh as a binary PLY file [µm] (identical bytes for identical parts)."""
        return self.mesh.export(file_type="ply", encoding="binary")


def family_names() -> tuple[str, ...]:
    """Names of the part families, in corpus order."""
    return tuple(FAMILIES)


def _check_seed(seed: int) -> int:
    if not is_integer(seed) or seed < 0:
        raise ValueError(f"corpus seed must be a non-negative integer, got {seed!r}")
    return int(seed)


def family_rng(family: str, seed: int) -> np.random.Generator:
    """The generator that draws the part of ``family`` in corpus ``seed``.

    Keyed by ``[seed, crc32(family)]``, so a family's stream depends on nothing else.
    """
    if family not in FAMILIES:
        raise ValueError(f"unknown part family {family!r}; families: {', '.join(FAMILIES)}")
    return np.random.default_rng([_check_seed(seed), zlib.crc32(family.encode())])


def make_part(family: str, seed: int = 0) -> Part:
    """Generate the part of one family for corpus ``seed``.

    Raises
    ------
    ValueError
        If the family is unknown or the seed is not a non-negative integer.
    """
    rng = family_rng(family, seed)
    generator, _ = FAMILIES[family]
    mesh = generator(rng)
    mesh.vertices.flags.writeable = False
    mesh.faces.flags.writeable = False
    seed = int(seed)
    return Part(
        name=family if seed == 0 else f"{family}-s{seed}",
        family=family,
        seed=seed,
        mesh=mesh,
        description=str(mesh.metadata.get("description", "")),
    )


def corpus(seed: int = 0, families: Sequence[str] | None = None) -> list[Part]:
    """The reach corpus for ``seed``: one part per family, in :data:`FAMILIES` order.

    Parameters
    ----------
    seed : int
        Corpus seed; 0 is the corpus the planner is tuned on, others are held-out variants.
    families : sequence of str, optional
        A subset of the families (default: all).
    """
    _check_seed(seed)
    names = family_names() if families is None else tuple(families)
    return [make_part(name, seed) for name in names]


def _default_parts_dir() -> pathlib.Path:
    uid = os.getuid() if hasattr(os, "getuid") else "user"
    return pathlib.Path(tempfile.gettempdir()) / f"probe-parts-{uid}"


def write_part(part: Part, directory: str | pathlib.Path) -> pathlib.Path:
    """Write ``<directory>/<part.name>.ply`` (binary, µm) unless it already holds these bytes.

    The file is replaced atomically, so a concurrent reader never sees half a file.
    """
    directory = pathlib.Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f"{part.name}.ply"
    data = part.ply_bytes()
    if path.is_file() and path.read_bytes() == data:
        return path
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)
    return path


def write_corpus(directory: str | pathlib.Path, seed: int = 0) -> list[pathlib.Path]:
    """Write one binary PLY per part of corpus ``seed`` into ``directory`` [µm]."""
    return [write_part(part, directory) for part in corpus(seed)]


def part_object(part: Part, directory: str | pathlib.Path | None = None) -> ObjectModel:
    """The part as a planner object (through its PLY file and :func:`load_object`).

    Parameters
    ----------
    part : Part
    directory : str or pathlib.Path, optional
        Where the PLY file goes (default: ``<tmp>/probe-parts-<uid>``). The object's
        ``digest`` is that of the file bytes, so graph caches recognise the part.
    """
    directory = _default_parts_dir() if directory is None else directory
    return load_object(write_part(part, directory), name=part.name)


# ---------------------------------------------------------------------------------------
# Measures, pictures, command line


def _surface_points(mesh: trimesh.Trimesh, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Deterministic points spread over every face, about one per ``step²/2`` of area.

    Each face gets its centroid, then points of the R2 low-discrepancy sequence folded
    into the triangle. Returns the points, shape (n, 3) [µm], and their face indices.
    """
    tri = np.asarray(mesh.triangles)
    count = np.maximum(1, np.ceil(np.asarray(mesh.area_faces) / (0.5 * step**2))).astype(int)
    face = np.repeat(np.arange(len(tri)), count)
    k = np.arange(len(face)) - np.repeat(np.cumsum(count) - count, count)
    g = 1.32471795724474602596  # plastic number: the R2 sequence's generator
    a = np.mod(0.5 + k / g, 1.0)
    b = np.mod(0.5 + k / g**2, 1.0)
    fold = a + b > 1.0
    a, b = np.where(fold, 1.0 - a, a), np.where(fold, 1.0 - b, b)
    a, b = np.where(k == 0, 1.0 / 3.0, a), np.where(k == 0, 1.0 / 3.0, b)
    t = tri[face]
    points = t[:, 0] + a[:, None] * (t[:, 1] - t[:, 0]) + b[:, None] * (t[:, 2] - t[:, 0])
    return points, face


def wall_thickness(
    mesh: trimesh.Trimesh, limit: float = 2 * MIN_WALL_UM, *, step: float = 10.0
) -> float:
    """Thinnest wall of a closed mesh, measured by inward rays, up to ``limit`` [µm].

    From points spread over the whole surface (every face's centroid plus about one
    point per ``step²/2`` of area) a ray goes inward, against the face normal; the
    distance to the first face it leaves the solid through, among faces turned within
    45° of the opposite way, is the local wall thickness (through a plate, across a pin
    or tooth, from a hole to the nearest outer face, across a wedge near its edge).
    Faces meeting at an edge at 45° or more, e.g. the sides of a corner, do not make a
    wall: near any corner sharper than 90° a ray leaves through the neighbouring face
    after an arbitrarily short path. Each ray segment (length ``limit``) is tested
    against the triangles whose bounding boxes it overlaps (a bulk R-tree query), with a
    vectorised Möller–Trumbore test.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        Closed, outward-oriented mesh [µm].
    limit : float
        Walls thicker than this are reported as ``limit`` [µm].
    step : float
        Spacing of the ray origins on the surface [µm].

    Returns
    -------
    float
        ``min(thinnest wall, limit)`` [µm].
    """
    return thinnest_wall(mesh, limit, step=step)[0]


def thinnest_wall(
    mesh: trimesh.Trimesh, limit: float = 2 * MIN_WALL_UM, *, step: float = 10.0
) -> tuple[float, np.ndarray | None]:
    """:func:`wall_thickness` and where it is: ``(thickness, point)``.

    ``point`` (shape (3,), µm, mesh coordinates) is the ray origin of the thinnest wall,
    or ``None`` when every wall is at least ``limit`` thick.
    """
    origin, face = _surface_points(mesh, step)
    normals = np.asarray(mesh.face_normals)
    direction = -normals[face]
    tri = np.asarray(mesh.triangles)
    end = origin + limit * direction
    # Broad phase: triangles whose bounding boxes overlap the ray segment's (bulk R-tree).
    j, counts = mesh.triangles_tree.intersection_v(np.minimum(origin, end), np.maximum(origin, end))
    j = j.astype(np.int64)
    i = np.repeat(np.arange(len(origin)), counts.astype(np.int64))
    # A wall is material between roughly opposite faces: the ray must leave through a
    # face whose outward normal is within 45° of the ray (this also drops the ray's own
    # face and the faces beside it at an edge, where any corner sharper than 90° would
    # otherwise read as a wall of zero thickness).
    facing = np.einsum("ij,ij->i", normals[j], direction[i]) > _WALL_COS
    i, j = i[facing], j[facing]
    # Narrow phase: Möller–Trumbore on the candidate pairs.
    edge1, edge2 = tri[j, 1] - tri[j, 0], tri[j, 2] - tri[j, 0]
    d = direction[i]
    pvec = np.cross(d, edge2)
    det = np.einsum("ij,ij->i", edge1, pvec)
    ok = np.abs(det) > 1e-12
    inv = 1.0 / np.where(ok, det, 1.0)
    tvec = origin[i] - tri[j, 0]
    u = np.einsum("ij,ij->i", tvec, pvec) * inv
    qvec = np.cross(tvec, edge1)
    v = np.einsum("ij,ij->i", d, qvec) * inv
    t = np.einsum("ij,ij->i", edge2, qvec) * inv
    eps = 1e-9
    hit = ok & (u >= -eps) & (v >= -eps) & (u + v <= 1 + eps) & (t > 1e-6)
    if not hit.any() or np.min(t[hit]) >= limit:
        return float(limit), None
    k = int(np.argmin(np.where(hit, t, np.inf)))
    return float(t[k]), origin[i[k]].copy()


def render_contact_sheet(
    parts: Sequence[Part], path: str | pathlib.Path, *, columns: int = 6, dpi: int = 90
) -> pathlib.Path:
    """Draw every part in one small 3D view with its name and extent, to a PNG.

    Parameters
    ----------
    parts : sequence of Part
    path : str or pathlib.Path
        Output PNG.
    columns : int
        Views per row.
    dpi : int
        Resolution.
    """
    from matplotlib.figure import Figure

    if not parts:
        raise ValueError("no parts to draw")
    rows = math.ceil(len(parts) / columns)
    fig = Figure(figsize=(2.3 * columns, 2.45 * rows))
    for i, part in enumerate(parts):
        ax = fig.add_subplot(rows, columns, i + 1, projection="3d")
        draw_mesh(ax, part.mesh, elev=24, azim=-58, alpha=0.95, axis_labels=False)
        ax.set_title(f"{part.name}\n{_fmt(*part.extent)} µm", fontsize=8, pad=-4)
    seeds = sorted({p.seed for p in parts})
    fig.suptitle(
        f"reach corpus, seed {', '.join(map(str, seeds))}: {len(parts)} parts (same scale "
        "in each view: its own largest extent)",
        fontsize=9,
    )
    fig.subplots_adjust(left=0.0, right=1.0, bottom=0.0, top=0.9, wspace=0.0, hspace=0.15)
    return save_png(fig, path, dpi=dpi)


def part_table(
    parts: Sequence[Part],
    *,
    contacts: Sequence[int] | None = None,
    walls: Sequence[float] | None = None,
    wall_limit: float = 40.0,
    markdown: bool = False,
) -> str:
    """A table of the parts, plain text or Markdown (the table of docs/reach-corpus.md).

    Columns: name, family, extent [µm], faces, volume [10⁶ µm³], volume / convex hull
    volume (1 = convex), then the thinnest wall [µm] (``walls``, shown as ``≥ wall_limit``
    at the limit) and the contact count (``contacts``) when given, then the description
    (in Markdown prefixed by what the family stands for).
    """
    header = ["name", "family", "extent [µm]", "faces", "volume [10⁶ µm³]", "vol/hull"]
    if walls is not None:
        header.append("wall [µm]")
    if contacts is not None:
        header.append("contacts")
    header.append("what it represents" if markdown else "drawn")
    rows = []
    for i, part in enumerate(parts):
        row = [
            part.name,
            part.family,
            _fmt(*part.extent),
            str(len(part.mesh.faces)),
            f"{part.volume / 1e6:.3g}",
            f"{part.volume / part.mesh.convex_hull.volume:.2f}",
        ]
        if walls is not None:
            row.append(f"≥ {wall_limit:.0f}" if walls[i] >= wall_limit else f"{walls[i]:.1f}")
        if contacts is not None:
            row.append(str(contacts[i]))
        row.append(f"{part.summary}: {part.description}" if markdown else part.description)
        rows.append(row)
    if markdown:
        lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        lines += ["| " + " | ".join([f"`{r[0]}`", *r[1:]]) + " |" for r in rows]
        return "\n".join(lines)
    widths = [max(len(h), *(len(r[k]) for r in rows)) for k, h in enumerate(header[:-1])]
    fmt = "  ".join(f"{{:<{w}}}" for w in widths) + "  {}"
    return "\n".join(fmt.format(*r) for r in [header, *rows])


def main(argv: list[str] | None = None) -> int:
    """Command line: write, draw and list the parts of one corpus seed."""
    parser = argparse.ArgumentParser(prog="probe-parts", description=__doc__.splitlines()[0])
    parser.add_argument("--write", type=pathlib.Path, metavar="DIR", help="write PLY files to DIR")
    parser.add_argument("--seed", type=int, default=0, help="corpus seed (default 0: the corpus)")
    parser.add_argument("--render", type=pathlib.Path, metavar="PNG", help="draw a contact sheet")
    parser.add_argument(
        "--contacts", action="store_true", help="also count the sampler's contact points"
    )
    parser.add_argument(
        "--walls", action="store_true", help="also measure each part's thinnest wall (rays)"
    )
    parser.add_argument("--markdown", action="store_true", help="print the table as Markdown")
    parser.add_argument(
        "--family",
        action="append",
        choices=family_names(),
        metavar="NAME",
        help=f"only this family (repeatable); families: {', '.join(family_names())}",
    )
    args = parser.parse_args(argv)
    if args.seed < 0:
        parser.error(f"--seed must be a non-negative integer, got {args.seed}")

    parts = []
    for family in args.family or family_names():
        part = make_part(family, args.seed)
        parts.append(part)
        print(
            f"[parts] {part.name}: {_fmt(*part.extent)} µm, {len(part.mesh.faces)} faces",
            file=sys.stderr,
        )
    if args.write:
        for part in parts:
            print(f"[parts] wrote {write_part(part, args.write)}", file=sys.stderr)
    counts = None
    if args.contacts:
        from probe_planner.core.contacts import sample_contacts

        with tempfile.TemporaryDirectory() as tmp:
            counts = [
                sample_contacts(part_object(p, args.write or tmp), None, np.random.default_rng(0)).n
                for p in parts
            ]
    walls = None
    if args.walls:
        walls = [wall_thickness(p.mesh, 40.0, step=5.0) for p in parts]
    if args.render:
        print(f"[parts] contact sheet: {render_contact_sheet(parts, args.render)}", file=sys.stderr)
    print(part_table(parts, contacts=counts, walls=walls, markdown=args.markdown))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
