"""probe_common.memory: freed large arrays leave the process once the threshold is fixed.

Each case runs in a fresh interpreter (the setting is the process's). The oracle is the
process's own VmRSS: a 16 MiB array freed first raises glibc's dynamic threshold, so that
ten 8 MiB arrays then come from the heap, and freeing them (a small array allocated after
them pins the heap's top) returns nothing by default; with the threshold fixed at 128 KiB
they are mappings of their own and their 80 MiB leave the process when freed.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

from probe_common.memory import map_large_allocations

CODE = """
import sys
import numpy as np
from probe_common.memory import map_large_allocations
def rss():
    for line in open("/proc/self/status"):
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) * 1024
if sys.argv[1] == "fixed":
    assert map_large_allocations(128 * 1024)
a = np.ones(2 * 2**20)
del a
before = rss()
blocks = [np.ones(2**20) for _ in range(10)]
pin = np.ones(100_000)
del blocks
print((rss() - before) / 2**20)
"""


def _retained_mib(mode: str) -> float:
    out = subprocess.run(
        [sys.executable, "-c", CODE, mode], capture_output=True, text=True, check=True, timeout=60
    )
    return float(out.stdout)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="VmRSS and glibc's mallopt")
def test_freed_arrays_leave_the_process_with_a_fixed_threshold():
    if not map_large_allocations(4 * 1024 * 1024):
        pytest.skip("not glibc: mallopt is unavailable and the call does nothing")
    # By default the 80 MiB stay (the mechanism the planner works around) ...
    assert _retained_mib("default") > 60
    # ... and with the threshold fixed they are returned.
    assert _retained_mib("fixed") < 8


def test_a_threshold_must_be_positive():
    with pytest.raises(ValueError, match="threshold must be > 0 bytes, got 0"):
        map_large_allocations(0)
