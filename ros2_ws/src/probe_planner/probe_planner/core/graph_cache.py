"""The graph's disk cache: saving, loading or building a graph under the name its inputs
give it (:class:`~probe_planner.core.cell_spec.CellSpec` and its cache key).

One .npz per graph holds the graph *and* the orientation-independent stability tables,
so a reload skips every expensive step (only the contact sampling, ~0.1 s, is redone:
the key is computed from its result, so a changed sampler never reuses a stale file).
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from probe_planner.core import stability_tables
from probe_planner.core.cell_model import CellModel, Progress, make_cell_model, no_progress
from probe_planner.core.cell_spec import CellSpec
from probe_planner.core.errors import CacheError
from probe_planner.core.graph import GraphStats, ManipulationGraph, build_graph
from probe_planner.core.grasp_catalogue import make_grasp_catalogue
from probe_planner.core.sampling import sample_orientations


def default_cache_dir() -> Path:
    """``$PROBE_PLANNER_CACHE`` or ``~/.cache/probe_planner`` (CLI and node alike)."""
    env = os.environ.get("PROBE_PLANNER_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "probe_planner"


def save_graph(graph: ManipulationGraph, path: Path, key: str) -> None:
    """Write graph and stability tables to ``path`` (uncompressed .npz: reload is a copy)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".tmp{os.getpid()}")
    table = graph.cell.stability
    arrays = {
        "key": np.array(key),
        "stats": np.array(json.dumps(graph.stats.to_dict())),
        "node_orient": graph.node_orient,
        "node_grasp": graph.node_grasp,
        "indptr": graph.adjacency.indptr,
        "indices": graph.adjacency.indices,
        "data": graph.adjacency.data,
        "edge_src": graph.edge_src,
        "triples": table.triples,
        "is_fc": table.is_fc,
        "quality": table.quality,
        "largest_scc": np.array(graph.largest_scc_nodes),
    }
    if graph.cell.pulloff is not None:
        arrays["pulloff"] = graph.cell.pulloff
    with open(tmp, "wb") as fh:
        np.savez(fh, **arrays)
    os.replace(tmp, path)  # atomic: a crash never leaves a half-written cache file


def load_graph(path: Path, spec: CellSpec) -> ManipulationGraph:
    """Read a graph written by :func:`save_graph`; CacheError if it is not ``spec``'s."""
    t0 = time.perf_counter()
    key, params = spec.cache_key(), spec.params
    try:
        with np.load(path, allow_pickle=False) as z:
            if str(z["key"]) != key:
                raise CacheError(f"cache file {path} belongs to another graph")
            stats = json.loads(str(z["stats"]))
            node_orient = z["node_orient"]
            node_grasp = z["node_grasp"]
            n = len(node_orient)
            adjacency = sp.csr_matrix((z["data"], z["indices"], z["indptr"]), shape=(n, n))
            edge_src = z["edge_src"]
            table = stability_tables.StabilityTable(
                triples=z["triples"],
                is_fc=z["is_fc"],
                quality=z["quality"],
                n_contacts=len(spec.points_object),
                mu=params.mu,
                f_max=params.f_max,
                sides=params.pyramid_sides,
                torque_scale=spec.torque_scale,
            )
            pulloff = z["pulloff"] if "pulloff" in z.files else None
            # Files written before the component size was stored: computed on demand.
            largest_scc = int(z["largest_scc"]) if "largest_scc" in z.files else None
    except (OSError, KeyError, ValueError, EOFError) as exc:
        raise CacheError(f"cannot read graph cache {path}: {exc}") from None
    if params.adhesion and pulloff is None:
        raise CacheError(f"cache file {path} lacks the adhesion table")
    cell = CellModel(spec, table, pulloff)
    oset = sample_orientations(
        params.sampling, params.generations, params.theta_samp, params.axis_max_level
    )
    stats.update(build_time_s=time.perf_counter() - t0, from_cache=True)
    graph = ManipulationGraph(
        cell=cell,
        catalogue=make_grasp_catalogue(table),
        orientations=oset,
        node_orient=node_orient,
        node_grasp=node_grasp,
        adjacency=adjacency,
        edge_src=edge_src,
        stats=GraphStats(**stats),
    )
    if largest_scc is not None:
        graph.__dict__["largest_scc_nodes"] = largest_scc  # the cached_property's slot
    return graph


def load_or_build_graph(
    spec: CellSpec, cache_dir: Path | None, progress: Progress = no_progress
) -> ManipulationGraph:
    """Reload graph and tables from ``cache_dir`` when ``spec``'s key matches, else build
    and store. The file is ``graph-<first 24 hex digits of the key>.npz``.

    The cell (stability tables included) is ``graph.cell``.
    """
    key = spec.cache_key()
    path = None if cache_dir is None else Path(cache_dir) / f"graph-{key[:24]}.npz"
    if path is not None and path.exists():
        try:
            graph = load_graph(path, spec)
            progress(f"graph loaded from cache {path} in {graph.stats.build_time_s:.2f} s")
            return graph
        except CacheError as exc:
            progress(f"ignoring unusable cache: {exc}; rebuilding")
    cell = make_cell_model(spec, progress=progress)
    graph = build_graph(cell, progress)
    if path is not None:
        try:
            save_graph(graph, path, key)
            progress(f"graph cached in {path}")
        except OSError as exc:
            progress(f"could not write graph cache {path}: {exc}")
    return graph
