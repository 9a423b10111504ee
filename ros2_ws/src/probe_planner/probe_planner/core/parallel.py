"""Both cores for the cold build: independent chunks of vectorised work on a thread pool.

The heavy steps of a graph build (the stability table, the eligibility tables, the
rotation and gait edges) are loops over independent chunks whose time is spent inside
numpy's compiled loops and BLAS, which release the GIL; so threads run them side by side,
with no copy of the inputs (processes would pickle them) and no memory outside this
process's own accounting. Every chunk is computed exactly as in a serial loop and the
results come back in chunk order, so a build is the same bit for bit whatever the number
of workers (tests/unit/test_parallel_build.py: the stability table;
tests/integration/test_chunked_build.py: a whole graph).

The number of workers is ``$PROBE_PLANNER_WORKERS`` if set (1 = serial, in this thread),
else the CPUs this process may run on.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import TypeVar

from probe_planner.core.errors import ConfigError

T = TypeVar("T")
R = TypeVar("R")

#: Environment variable overriding the number of build workers.
WORKERS_ENV = "PROBE_PLANNER_WORKERS"


def build_workers() -> int:
    """Threads a build may use: ``$PROBE_PLANNER_WORKERS`` or the CPUs available (≥ 1)."""
    value = os.environ.get(WORKERS_ENV, "").strip()
    if value:
        if not value.isdigit() or int(value) < 1:
            raise ConfigError(f"{WORKERS_ENV} must be a positive integer, got {value!r}")
        return int(value)
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def map_chunks(fn: Callable[[T], R], chunks: Iterable[T], workers: int | None = None) -> list[R]:
    """``[fn(c) for c in chunks]``, on ``workers`` threads (default :func:`build_workers`).

    Results are in chunk order; an exception of any chunk is raised here. With one worker
    (or one chunk) everything runs in the calling thread.
    """
    items: Sequence[T] = chunks if isinstance(chunks, Sequence) else list(chunks)
    n = build_workers() if workers is None else int(workers)
    if n <= 1 or len(items) <= 1:
        return [fn(c) for c in items]
    with ThreadPoolExecutor(max_workers=min(n, len(items))) as pool:
        return list(pool.map(fn, items))
