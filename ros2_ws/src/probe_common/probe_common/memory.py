"""Where large arrays live: glibc's heap or their own mappings (no ROS).

glibc serves an allocation above ``M_MMAP_THRESHOLD`` (128 KiB) with a mapping of its own,
returned to the system when freed, and anything smaller from the heap, which keeps what
is freed. By default the threshold is *dynamic*: each freed mapping raises it to that
mapping's size, up to 32 MiB. A planner query allocates and frees many arrays of 1–30 MiB
(join tables, tail rows, rotation checks), so after the first query these come from the
heap and stay there: measured on the core graph (bracket, 740 740 nodes), the planner's
resident memory went from 454 MiB after loading its graph from the cache to 808–896 MiB
between queries, none of it in use (549 MiB with the threshold fixed; docs/benchmarks.md,
"Memory between queries").

:func:`map_large_allocations` fixes the threshold (and the heap's trim threshold at twice
it), which also stops the dynamic growth. The planner sets it per phase
(:data:`QUERY_MMAP_THRESHOLD` while it plans, :data:`BUILD_MMAP_THRESHOLD` while it
builds: the build's thread pool allocates 1–4 MiB temporaries by the thousand, and
mapping each costs a system call and fresh zeroed pages: a 128 KiB threshold made the core
graph's cold build 6 → 11 s). The setting is the process's; on other C libraries the call
does nothing and returns False.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import functools

__all__ = ["BUILD_MMAP_THRESHOLD", "QUERY_MMAP_THRESHOLD", "map_large_allocations"]

#: Threshold while a query runs [bytes]: glibc's default start value, held fixed.
QUERY_MMAP_THRESHOLD = 128 * 1024
#: Threshold while a graph is built or loaded [bytes].
BUILD_MMAP_THRESHOLD = 4 * 1024 * 1024

# glibc's mallopt parameters (malloc.h)
_M_TRIM_THRESHOLD = -1
_M_MMAP_THRESHOLD = -3


@functools.cache
def _mallopt():
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name)
        func = libc.mallopt
    except (OSError, AttributeError, TypeError):  # not glibc (musl, macOS): no mallopt
        return None
    func.argtypes = (ctypes.c_int, ctypes.c_int)
    func.restype = ctypes.c_int
    return func


def map_large_allocations(threshold: int) -> bool:
    """Serve allocations of more than ``threshold`` bytes [bytes, > 0] with their own
    mappings (returned to the system when freed), with no dynamic growth of the threshold;
    the heap is trimmed when more than ``2 · threshold`` is free at its top.

    Returns
    -------
    bool
        True when glibc took both settings.
    """
    if threshold <= 0:
        raise ValueError(f"threshold must be > 0 bytes, got {threshold}")
    mallopt = _mallopt()
    if mallopt is None:
        return False
    return bool(mallopt(_M_MMAP_THRESHOLD, int(threshold))) and bool(
        mallopt(_M_TRIM_THRESHOLD, 2 * int(threshold))
    )
