"""Graspability over a sweep of plate thickness × width and pin diameter × length.

``python -m probe_tools.reach_sweep --output docs/img/reach-sweep.png`` builds plates
(a rectangle, 2:3, with one hole) and pins (a cylinder) over a grid of sizes and, at
``--orientations`` Haar-uniform orientations (seed 0), decides whether an eligible grasp
exists (accessibility, exact cone test, force closure):

- over the planner's own 44 contacts (the necessary condition of a plan), with the rim
  rule of the contact sampler (``narrow_regions``) on (shipped) and off (before);
- over the dense oracle's contacts (:mod:`probe_tools.reach_oracle`).

A pair of orientations can only be planned when both are graspable, so this is the
ceiling of reach over the sweep, measured without building a graph; the reach benchmark
measures the plans themselves. Figures and the plot: docs/reach.md.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np
from shapely.geometry import box

from probe_common.probes import default_probe_set
from probe_planner.core.contacts import sample_contacts
from probe_planner.core.mesh import load_object
from probe_planner.core.params import PlannerParams
from probe_planner.core.solids import cylinder_z, disc, extrude, finish_mesh
from probe_tools.reach_oracle import DenseOracle

THICKNESS_UM = (8.0, 12.0, 20.0, 30.0)
WIDTH_UM = (100.0, 250.0, 500.0)
DIAMETER_UM = (10.0, 15.0, 25.0, 40.0)
LENGTH_UM = (100.0, 200.0, 400.0)


def _plate(t: float, w: float):
    outline = box(0, 0, w, 2 * w / 3).difference(disc(w / 3, w / 3, w / 8))
    return finish_mesh(extrude(outline, 0, t))


def _pin(d: float, length: float):
    return finish_mesh(cylinder_z(0, 0, d / 2, 0, length))


def _graspable_shares(obj, quats: np.ndarray) -> tuple[float, float, float]:
    """Share of orientations graspable: planner contacts with / without the rim rule, dense."""
    probes, params = default_probe_set(), PlannerParams()
    out = []
    for narrow in (True, False):
        c = sample_contacts(obj, 44, np.random.default_rng(0), narrow_regions=narrow)
        oracle = DenseOracle(obj, probes, params)
        oracle.points, oracle.normals = c.points, c.normals  # only the planner's contacts
        rng = np.random.default_rng(0)
        out.append(np.mean([oracle.graspable(q, rng) is not False for q in quats]))
    dense = DenseOracle(obj, probes, params)
    rng = np.random.default_rng(0)
    out.append(np.mean([dense.graspable(q, rng) is not False for q in quats]))
    return tuple(float(x) for x in out)


def run(n_orientations: int, workdir: Path, progress=print) -> dict:
    """Every size of both sweeps: {"plates": [...], "pins": [...]} with the three shares."""
    from scipy.spatial.transform import Rotation

    quats = Rotation.random(n_orientations, random_state=0).as_quat()
    res = {"plates": [], "pins": [], "orientations": n_orientations}
    for kind, sizes_a, sizes_b, make in (
        ("plates", THICKNESS_UM, WIDTH_UM, _plate),
        ("pins", DIAMETER_UM, LENGTH_UM, _pin),
    ):
        for a in sizes_a:
            for b in sizes_b:
                path = workdir / f"{kind}-{a:g}-{b:g}.ply"
                path.write_bytes(make(a, b).export(file_type="ply"))
                shares = _graspable_shares(load_object(path), quats)
                res[kind].append((a, b, *shares))
                progress(f"{kind} {a:g} × {b:g} µm: graspable {shares}")
    return res


def plot(res: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(12, 7), constrained_layout=True)
    titles = ("planner contacts (rims: shipped)", "planner contacts, no rim rule", "dense oracle")
    for row, (kind, xs, ys, xl, yl) in enumerate(
        (
            ("plates", THICKNESS_UM, WIDTH_UM, "thickness [µm]", "width [µm]"),
            ("pins", DIAMETER_UM, LENGTH_UM, "diameter [µm]", "length [µm]"),
        )
    ):
        table = {(a, b): s for a, b, *s in res[kind]}
        for col in range(3):
            grid = np.array([[table[(x, y)][col] for x in xs] for y in ys]) * 100
            ax = axes[row, col]
            im = ax.imshow(grid, vmin=0, vmax=100, cmap="viridis", origin="lower")
            ax.set_xticks(range(len(xs)), [f"{x:g}" for x in xs])
            ax.set_yticks(range(len(ys)), [f"{y:g}" for y in ys])
            ax.set_xlabel(xl)
            ax.set_ylabel(yl)
            ax.set_title(f"{kind}: {titles[col]}", fontsize=9)
            for i in range(len(ys)):
                for j in range(len(xs)):
                    ax.text(j, i, f"{grid[i, j]:.0f}", ha="center", va="center", color="w")
    fig.colorbar(im, ax=axes, shrink=0.6, label="graspable orientations [%]")
    fig.suptitle(f"eligible grasp exists, {res['orientations']} Haar orientations (seed 0)")
    fig.savefig(path, dpi=90)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m probe_tools.reach_sweep", description=__doc__)
    p.add_argument("--orientations", type=int, default=40)
    p.add_argument("--output", type=Path, default=None, help="PNG of the sweep")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="probe-sweep-") as d:
        res = run(args.orientations, Path(d), lambda s: print(s, file=sys.stderr, flush=True))
    for kind in ("plates", "pins"):
        print(f"| {kind} | size [µm] | planner contacts | no rim rule | dense oracle |")
        print("|---|---|---|---|---|")
        for a, b, s1, s2, s3 in res[kind]:
            print(f"| | {a:g} × {b:g} | {100 * s1:.0f} % | {100 * s2:.0f} % | {100 * s3:.0f} % |")
    if args.output is not None:
        plot(res, args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
