"""Sampling quality of an SO(3) sample set: covering radius, spread, the paper's §5.1 table.

Evaluation of :mod:`probe_planner.core.sampling`, not part of planning: the benchmarks
(``probe-bench paper``) and the tests use it, a cell never does (docs/sampling.md §5
"Covering radius" and §6 "Sampling quality").

- :func:`covering_radius`: the largest angle from an orientation (of SO(3), or of a ball)
  to its nearest sample, estimated from below (random probes, then hill climbing);
- :func:`nearest_neighbour_angles`, :func:`sampling_spread`: how evenly spaced the samples
  are;
- :func:`random_euler_quaternions`: the non-Haar baseline (uniform ZYZ Euler angles);
- :func:`sampling_quality_table`: octa/ico vs random samplings of the same sizes.

Quaternions are ``[x, y, z, w]`` (SciPy order); angles in radians. Randomness is a
required ``rng: numpy.random.Generator``.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

from probe_common.rotations import angle_between, unit_quaternions
from probe_common.validators import is_integer
from probe_planner.core.errors import InvalidRequestError
from probe_planner.core.sampling import SAMPLING_KINDS, OrientationSet, sample_orientations

__all__ = [
    "covering_radius",
    "nearest_neighbour_angles",
    "random_euler_quaternions",
    "sampling_quality_table",
    "sampling_spread",
]


def _samples_quaternions(samples: OrientationSet | np.ndarray) -> np.ndarray:
    """The samples as a float64 (M, 4) array, M ≥ 1; arrays are checked as unit quaternions
    (``probe_common.rotations.unit_quaternions``: the one strictness policy)."""
    if isinstance(samples, OrientationSet):
        return np.asarray(samples.quaternions, dtype=float)
    q = unit_quaternions(samples, "samples")
    if q.ndim != 2 or len(q) == 0:
        raise InvalidRequestError(f"samples must have shape (M, 4) with M ≥ 1, got {q.shape}")
    return q


#: Chunk of probe rotations per dense nearest-neighbour product (bounded memory).
_CHUNK = 8192


def _nearest_dot(probes: np.ndarray, samples: np.ndarray) -> np.ndarray:
    """max_i |probe·q_i| per probe (chunked); the nearest sample's angle is 2·arccos of it."""
    out = np.empty(len(probes))
    for start in range(0, len(probes), _CHUNK):
        block = probes[start : start + _CHUNK]
        out[start : start + len(block)] = np.abs(block @ samples.T).max(axis=1)
    return out


def _dot_to_angle(dot: np.ndarray) -> np.ndarray:
    return 2.0 * np.arccos(np.clip(dot, -1.0, 1.0))


def _random_in_ball(n: int, rng: np.random.Generator, max_angle: float | None) -> np.ndarray:
    """n Haar-uniform unit quaternions, restricted (by rejection) to angle ≤ max_angle."""
    if max_angle is None or max_angle >= math.pi:
        return Rotation.random(n, rng=rng).as_quat()
    # Haar measure of the ball: (ω − sin ω)/π; draw enough that one round usually suffices.
    accept = (max_angle - math.sin(max_angle)) / math.pi
    chunks, have = [], 0
    while have < n:
        draw = int(min(max(1.2 * (n - have) / accept + 64, 64), 5_000_000))
        q = Rotation.random(draw, rng=rng).as_quat()
        q = q[2.0 * np.arccos(np.clip(np.abs(q[:, 3]), 0.0, 1.0)) <= max_angle]
        chunks.append(q)
        have += len(q)
    return np.concatenate(chunks)[:n]


def covering_radius(
    oset: OrientationSet | np.ndarray,
    rng: np.random.Generator,
    n_probe: int = 200_000,
    *,
    max_angle: float | None = None,
    n_refine: int = 128,
    refine_iters: int = 80,
) -> float:
    """Covering radius of the samples: the largest angle from an orientation to its nearest sample.

    ``max over R ∈ B of min_i angle(R, R_i)`` with B = SO(3), or the ball B of rotations of
    angle ≤ ``max_angle`` (pass ``oset.max_sampled_angle`` for the region the sampling is
    meant to cover). Estimated from below: ``n_probe`` Haar-uniform random orientations in B
    (``Rotation.random`` with ``rng``, rejection for the ball), then the ``n_refine`` worst
    ones are hill-climbed (random perturbations with adaptive step, kept inside B) towards
    the local maximum of the distance, i.e. a vertex of the Voronoi diagram of the samples.
    Any probe's distance is an attained value, so the result never exceeds the truth. With
    the defaults it is within 1e-8 rad of the known 62.80° of the octahedral group, and
    independent seeds agree to ~1e-8 rad on the paper-default octa/ico sets (~1 s each);
    a deeper, unvisited hole is possible in principle (see ``docs/sampling.md``).

    Parameters
    ----------
    oset : OrientationSet or ndarray, shape (M, 4)
        The samples (unit quaternions ``[x, y, z, w]`` if an array).
    rng : numpy.random.Generator
        Source of randomness (required).
    n_probe : int
        Number of random probes (≥ 1).
    max_angle : float or None
        Radius of the ball B [rad], in (0, π]; None for the whole SO(3).
    n_refine : int
        Number of worst probes refined (≥ 0).
    refine_iters : int
        Hill-climbing iterations per refined probe (≥ 0).

    Returns
    -------
    float
        Covering radius estimate [rad] (a lower bound of the true value).
    """
    if not isinstance(rng, np.random.Generator):
        raise InvalidRequestError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    for name, value, low in (("n_probe", n_probe, 1), ("n_refine", n_refine, 0),
                             ("refine_iters", refine_iters, 0)):  # fmt: skip
        if not is_integer(value) or value < low:
            raise InvalidRequestError(f"{name} must be an integer ≥ {low}, got {value!r}")
    if max_angle is not None:
        max_angle = float(max_angle)
        if not (math.isfinite(max_angle) and 0 < max_angle <= math.pi):
            raise InvalidRequestError(f"max_angle must be in (0, π] [rad], got {max_angle!r}")
    samples = _samples_quaternions(oset)

    probes = _random_in_ball(int(n_probe), rng, max_angle)
    dot = _nearest_dot(probes, samples)
    best = float(_dot_to_angle(dot.min()))
    if n_refine == 0 or refine_iters == 0:
        return best

    k = min(int(n_refine), len(probes))
    worst = np.argpartition(dot, k - 1)[:k]
    q, d = probes[worst], dot[worst]  # d: nearest |dot|, smaller is farther
    step = np.full(k, 0.05)  # [rad], adapted per probe
    n_cand = 24
    for _ in range(int(refine_iters)):
        rv = rng.normal(size=(k, n_cand, 3)) * (step / math.sqrt(3.0))[:, None, None]
        cand = (
            Rotation.from_rotvec(rv.reshape(-1, 3)) * Rotation.from_quat(np.repeat(q, n_cand, 0))
        ).as_quat()
        cd = _nearest_dot(cand, samples)
        if max_angle is not None:
            outside = 2.0 * np.arccos(np.clip(np.abs(cand[:, 3]), 0.0, 1.0)) > max_angle
            cd[outside] = np.inf
        cd = cd.reshape(k, n_cand)
        j = np.argmin(cd, axis=1)
        cmin = cd[np.arange(k), j]
        improved = cmin < d
        q = np.where(improved[:, None], cand.reshape(k, n_cand, 4)[np.arange(k), j], q)
        d = np.where(improved, cmin, d)
        step = np.where(improved, np.minimum(step * 1.5, 0.2), step * 0.6)
        if np.all(step < 1e-9):
            break
    return max(best, float(_dot_to_angle(d.min())))


def nearest_neighbour_angles(quaternions: object) -> np.ndarray:
    """Angle from each sample to its nearest other sample [rad].

    Parameters
    ----------
    quaternions : array_like, shape (M, 4)
        Unit quaternions ``[x, y, z, w]``, M ≥ 2.

    Returns
    -------
    ndarray, shape (M,)
        ``min_{j ≠ i} angle(q_i, q_j)``.
    """
    q = _samples_quaternions(quaternions)
    m = len(q)
    if m < 2:
        raise InvalidRequestError(f"need at least 2 samples, got {m}")
    nearest = np.empty(m, dtype=np.int64)
    for start in range(0, m, _CHUNK):
        block = np.abs(q[start : start + _CHUNK] @ q.T)
        rows = np.arange(len(block))
        block[rows, start + rows] = -np.inf  # exclude self
        nearest[start : start + len(block)] = np.argmax(block, axis=1)
    return angle_between(q, q[nearest])


def sampling_spread(quaternions: object) -> dict:
    """Spread statistics of the nearest-neighbour angles of a sample set.

    Parameters
    ----------
    quaternions : array_like, shape (M, 4)
        Unit quaternions ``[x, y, z, w]``.

    Returns
    -------
    dict
        ``n_samples``; ``nn_mean``, ``nn_std``, ``nn_min``, ``nn_max`` [rad] of the
        nearest-neighbour angles; ``nn_cv`` = std/mean (dimensionless).
    """
    nn = nearest_neighbour_angles(quaternions)
    mean = float(nn.mean())
    std = float(nn.std())
    return {
        "n_samples": len(nn),
        "nn_mean": mean,
        "nn_std": std,
        "nn_cv": std / mean if mean > 0 else math.inf,
        "nn_min": float(nn.min()),
        "nn_max": float(nn.max()),
    }


def random_euler_quaternions(n: int, rng: np.random.Generator) -> np.ndarray:
    """n orientations with ZYZ Euler angles uniform in [0, 2π) × [0, π] × [0, 2π) (not Haar).

    Returns
    -------
    ndarray, shape (n, 4)
        Unit quaternions ``[x, y, z, w]``.
    """
    angles = np.stack(
        [
            rng.uniform(0, 2 * math.pi, n),
            rng.uniform(0, math.pi, n),
            rng.uniform(0, 2 * math.pi, n),
        ],
        axis=1,
    )
    return Rotation.from_euler("ZYZ", angles).as_quat()


def sampling_quality_table(
    rng: np.random.Generator, generations: int = 4, theta_samp: float = math.pi / 6
) -> list[dict]:
    """Homogeneity of octa/ico sampling vs random sampling (paper §5.1).

    Rows: ``octa``, ``ico`` (geodesic samplings) and, at each of their sample counts M,
    ``random-euler`` (uniform ZYZ Euler angles) and ``random-quaternion`` (Haar,
    ``Rotation.random``). Each row is :func:`sampling_spread` plus ``sampler``; geodesic rows
    also carry ``edge_mean``, ``edge_std``, ``edge_cv`` of the elementary-rotation angles
    [rad] and ``n_elementary_rotations``.

    Parameters
    ----------
    rng : numpy.random.Generator
        Source of randomness for the random baselines (required).
    generations : int
        N of the geodesic samplings.
    theta_samp : float
        θ_samp [rad] of the geodesic samplings.

    Returns
    -------
    list of dict
    """
    if not isinstance(rng, np.random.Generator):
        raise InvalidRequestError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    rows = []
    counts = []
    for kind in SAMPLING_KINDS:
        oset = sample_orientations(kind, generations, theta_samp)
        row = {"sampler": kind, **sampling_spread(oset.quaternions)}
        ea = oset.edge_angle
        row.update(
            edge_mean=float(ea.mean()),
            edge_std=float(ea.std()),
            edge_cv=float(ea.std() / ea.mean()),
            n_elementary_rotations=oset.n_elementary_rotations,
        )
        rows.append(row)
        counts.append(oset.n_orientations)
    for m in counts:
        rows.append(
            {"sampler": "random-euler", **sampling_spread(random_euler_quaternions(m, rng))}
        )
        rows.append(
            {
                "sampler": "random-quaternion",
                **sampling_spread(Rotation.random(m, rng=rng).as_quat()),
            }
        )
    return rows
