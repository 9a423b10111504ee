"""What the benchmarks share: clocks, memory, formatting, the machine, the doc file, plots.

Public helpers of every ``probe-bench`` subcommand (:mod:`probe_tools.core_bench`,
:mod:`probe_tools.paper_bench`, :mod:`probe_tools.reach_bench`,
:mod:`probe_tools.closed_loop_bench`): a progress clock, peak RSS, number formats and
PASS/MISS words, summary statistics, the machine's description, Markdown tables and the
``benchmarks.md`` sections between ``<!-- BEGIN probe-bench ... -->`` markers, JSON output
and matplotlib off-screen.
"""

from __future__ import annotations

import json
import os
import platform
import resource
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

MIB = 1024.0**2


Progress = Callable[[str], None]


class Clock:
    """Progress printer: ``[  12.3 s] message`` on stderr, flushed."""

    def __init__(self, stream=None) -> None:
        self.t0 = time.perf_counter()
        self.stream = stream

    def elapsed(self) -> float:
        return time.perf_counter() - self.t0

    def __call__(self, message: str) -> None:
        stream = self.stream or sys.stderr
        print(f"[{self.elapsed():7.1f} s] {message}", file=stream, flush=True)


def rss_now_bytes() -> int:
    """Current resident set size [bytes] (Linux /proc; 0 elsewhere)."""
    try:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return 0


def rss_peak_bytes() -> int:
    """Peak RSS [bytes]: VmHWM (resettable) if available, else ``ru_maxrss``."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError):
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # KiB on Linux


def reset_peak_rss() -> bool:
    """Reset VmHWM to the current RSS (Linux ≥ 4.0); False when not possible."""
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
        return True
    except OSError:
        return False


def fmt_int(n: int | float) -> str:
    return f"{int(n):,}".replace(",", " ")


def fmt(x: float, digits: int = 2) -> str:
    return "–" if x is None or not np.isfinite(x) else f"{x:.{digits}f}"


def pass_miss(ok: bool) -> str:
    return "PASS" if ok else "MISS"


def summary_stats(values: Sequence[float]) -> dict:
    """avg, min, max, std (sample, ddof=1), p50, p95, n of the finite values."""
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=float)
    if len(v) == 0:
        nan = float("nan")
        return {"n": 0, "avg": nan, "min": nan, "max": nan, "std": nan, "p50": nan, "p95": nan}
    return {
        "n": len(v),
        "avg": float(v.mean()),
        "min": float(v.min()),
        "max": float(v.max()),
        "std": float(v.std(ddof=1)) if len(v) > 1 else 0.0,
        "p50": float(np.percentile(v, 50)),
        "p95": float(np.percentile(v, 95)),
    }


def machine_info() -> dict:
    """CPU, memory, OS, interpreter and library versions, load average, git commit."""
    info: dict = {
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "cpus": os.cpu_count(),
    }
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, timeout=10).stdout
        for line in out.splitlines():
            key, _, value = line.partition(":")
            if key.strip() in ("Model name", "CPU(s)", "Thread(s) per core", "Hypervisor vendor"):
                info[key.strip()] = value.strip()
    except (OSError, subprocess.SubprocessError):
        pass
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemTotal:"):
                    info["mem_total_gib"] = round(int(line.split()[1]) / 1024**2, 1)
    except OSError:
        pass
    import networkx
    import scipy

    info.update(numpy=np.__version__, scipy=scipy.__version__, networkx=networkx.__version__)
    try:
        here = Path(__file__).resolve().parent
        rev = subprocess.run(
            ["git", "-C", str(here), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
        )
        if rev.returncode == 0:
            info["git_commit"] = rev.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        pass
    info["loadavg_start"] = tuple(round(x, 2) for x in os.getloadavg())
    return info


def repo_docs_dir() -> Path | None:
    """``docs/`` of the source tree this module lives in (editable install), if any."""
    for parent in Path(__file__).resolve().parents:
        if (parent / "pyproject.toml").is_file() and (parent / "docs").is_dir():
            return parent / "docs"
    return None


def md_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


_DOC_HEADER = """# Benchmarks

Generated sections come from `probe-bench` (see `probe_tools/bench.py`); re-running the
command replaces only the text between its `BEGIN`/`END` markers.
"""


def write_doc_section(path: Path, name: str, text: str) -> None:
    """Replace (or append) the ``name`` generated section of the markdown file ``path``."""
    begin, end = f"<!-- BEGIN probe-bench {name} -->", f"<!-- END probe-bench {name} -->"
    block = f"{begin}\n{text.rstrip()}\n{end}\n"
    old = path.read_text() if path.exists() else _DOC_HEADER
    if begin in old and end in old:
        head, rest = old.split(begin, 1)
        _, tail = rest.split(end, 1)
        new = head + block + tail.lstrip("\n")
    else:
        new = old.rstrip() + "\n\n" + block
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(new)


def machine_md(info: dict) -> str:
    rows = [
        (
            "CPU",
            f"{info.get('Model name', '?')} ({info.get('CPU(s)', info.get('cpus'))} CPUs, "
            f"{info.get('Hypervisor vendor', 'bare metal')} VM)",
        ),
        ("Memory", f"{info.get('mem_total_gib', '?')} GiB"),
        ("OS", info.get("platform", "?")),
        (
            "Python / numpy / scipy / networkx",
            f"{info['python']} / {info['numpy']} / {info['scipy']} / {info['networkx']}",
        ),
        ("git commit", info.get("git_commit", "?") + " (plus uncommitted work in the tree)"),
        (
            "load average (1/5/15 min) at start → end",
            f"{info['loadavg_start']} → {info.get('loadavg_end', '?')}",
        ),
    ]
    return md_table(("machine", ""), rows)


def save_json(path: Path | None, payload: dict) -> None:
    if path is None:
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(payload, indent=1, default=json_default))


def json_default(obj):
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt
