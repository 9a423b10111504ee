"""``probe-bench cli``: the command line as a user meets it, timed as whole processes.

A user who brings a new part runs ``probe-plan --object part.ply ...`` and waits for the
prompt: interpreter start, imports, mesh, contacts, the graph build, the plan, the
process's exit. :mod:`probe_tools.core_bench` times the planner inside one process; this
benchmark times what the user waits for, each figure over ``--runs`` separate processes:

``--help``
    ``probe-plan --help`` (target ≤ 0.3 s): the parser alone, no planning stack.
cold first plan of a new part
    ``probe-plan --object NEW.ply --goal ...`` with an empty graph cache (target ≤ 4 s for
    a part whose graph has about 600 k nodes at the default settings; the default part is
    the bundled cam copied under a new name, 576 640 nodes). The A* kernel's compiled
    code (numba's cache, written once per installation) is warm, as on any machine where
    the planner has run once.
cached
    The same command again, the graph in the cache (target ≤ 0.5 s).
first plan after installing (no target)
    Cold, and numba's cache empty too (``NUMBA_CACHE_DIR`` a fresh directory): what the
    very first plan on a fresh installation costs.

Per process: wall time from spawn to exit (the figure the targets are about), wall time to
the answer (the first line of the plan on stdout; the rest is the interpreter's exit),
CPU time (user + system, from ``os.wait4``), peak RSS, and the graph's size and origin
from the plan file's ``stats.graph`` (``from_cache`` tells the cold runs from the cached).

Wall times on a shared machine vary with its load: the report gives the load average and
the CPU time beside every wall figure.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

from probe_tools.bench_report import (
    fmt_int,
    machine_info,
    machine_md,
    md_table,
    pass_miss,
    summary_stats,
    write_doc_section,
)

#: Targets [s], whole process (docs/benchmarks.md, "The command line as a user meets it").
TARGET_HELP_S = 0.3
TARGET_COLD_S = 4.0
TARGET_CACHED_S = 0.5

#: The query every run plans (start = identity): 44° about (0.53, 0.80, 0.27), a rotation
#: that every bundled part plans (one rotation on the cam), so the figures time the
#: command, not a search.
DEFAULT_GOAL = (0.2, 0.3, 0.1, 0.927)


@dataclass(frozen=True)
class CliConfig:
    """What ``probe-bench cli`` runs.

    Attributes
    ----------
    part : Path
        Mesh file of the part (copied under a new name for every cold run).
    goal : tuple of float
        Goal orientation ``[x, y, z, w]`` (normalised by ``probe-plan``); start identity.
    runs : int
        Processes per figure (≥ 1); the report gives their median and spread.
    install_runs : int
        Processes for the first-plan-after-installing figure (0 skips it: each compiles
        the A* kernel, tens of seconds).
    command : tuple of str
        How ``probe-plan`` is started (default: the console script beside this
        interpreter, else ``python -m probe_planner.cli.plan``).
    """

    part: Path
    goal: tuple[float, ...] = DEFAULT_GOAL
    runs: int = 3
    install_runs: int = 1
    command: tuple[str, ...] = field(default_factory=lambda: default_command())


def default_command() -> tuple[str, ...]:
    """The ``probe-plan`` a user runs: the console script of this environment if present."""
    script = Path(sys.executable).with_name("probe-plan")
    if script.exists():
        return (str(script),)
    return (sys.executable, "-m", "probe_planner.cli.plan")


@dataclass(frozen=True)
class ProcessRun:
    """One timed ``probe-plan`` process.

    Attributes
    ----------
    wall_s : float
        Spawn to exit [s].
    answer_s : float or None
        Spawn to the first line on stdout [s] (the plan's summary); None without output.
    cpu_s : float
        User + system time of the process [s].
    peak_rss_mib : float
        Peak resident set size [MiB].
    returncode : int
    nodes : int or None
        Graph nodes, from the plan file (None for ``--help``).
    from_cache : bool or None
        Whether the graph was loaded from the cache (None for ``--help``).
    """

    wall_s: float
    answer_s: float | None
    cpu_s: float
    peak_rss_mib: float
    returncode: int
    nodes: int | None = None
    from_cache: bool | None = None


#: Runs one command and prints its figures as one JSON line. The benchmark starts this
#: small interpreter rather than the command itself: a child's peak RSS (``ru_maxrss``)
#: counts the memory of the process it was forked from, until ``exec``, so a child forked
#: from the benchmark (numpy, scipy, trimesh: ~180 MiB) would report at least that much.
#: Spawned from here it counts this launcher's ~10 MiB at most. Standard library only.
_LAUNCHER = r"""
import json, os, sys, time
r, w = os.pipe()
t0 = time.perf_counter()
pid = os.posix_spawnp(sys.argv[1], sys.argv[1:], os.environ, file_actions=[
    (os.POSIX_SPAWN_DUP2, w, 1),
    (os.POSIX_SPAWN_OPEN, 2, os.devnull, os.O_WRONLY, 0),
])
os.close(w)
answer = None
while chunk := os.read(r, 65536):
    if answer is None and b"\n" in chunk:
        answer = time.perf_counter() - t0
_, status, usage = os.wait4(pid, 0)
print(json.dumps({
    "wall_s": time.perf_counter() - t0,
    "answer_s": answer,
    "cpu_s": usage.ru_utime + usage.ru_stime,
    "peak_rss_mib": usage.ru_maxrss / 1024.0,
    "returncode": os.waitstatus_to_exitcode(status),
}))
"""


def time_process(argv: Sequence[str], env: dict[str, str] | None = None) -> ProcessRun:
    """Run ``argv`` to its end: wall time, time to its first stdout line, CPU, peak RSS.

    Measured by :data:`_LAUNCHER` (the process's own ``os.wait4`` figures, not
    ``RUSAGE_CHILDREN``, whose peak RSS is the largest of every child so far).
    """
    done = subprocess.run(
        [sys.executable, "-S", "-c", _LAUNCHER, *argv],
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    if done.returncode != 0:
        raise RuntimeError(f"could not time {' '.join(argv)}: {done.stderr.strip()}")
    return ProcessRun(**json.loads(done.stdout))


def _plan_run(cfg: CliConfig, part: Path, cache: Path, out: Path, env) -> ProcessRun:
    goal = ",".join(f"{v:g}" for v in cfg.goal)
    argv = [*cfg.command, "--object", str(part), "--goal", goal, "--cache-dir", str(cache)]
    run = time_process([*argv, "--quiet", "--output", str(out)], env)
    if run.returncode not in (0, 3) or not out.exists():  # 3: no plan (its report is written)
        raise RuntimeError(
            f"probe-plan exited with {run.returncode} and no plan file: {' '.join(argv)}"
        )
    graph = json.loads(out.read_text()).get("stats", {}).get("graph", {})
    out.unlink()
    return replace(run, nodes=graph.get("nodes"), from_cache=graph.get("from_cache"))


def run_cli(cfg: CliConfig, progress=lambda _msg: None) -> dict:
    """Time ``--help``, cold, cached and first-after-installing runs; JSON-ready dict."""
    if cfg.runs < 1 or cfg.install_runs < 0:
        raise ValueError("runs must be ≥ 1 and install_runs ≥ 0")
    env = dict(os.environ)
    env.pop("PROBE_PLANNER_CACHE", None)
    res: dict = {
        "machine": machine_info(),
        "part": cfg.part.name,
        "goal": list(cfg.goal),
        "command": list(cfg.command),
        "runs": {"help": [], "cold": [], "cached": [], "install": []},
    }
    with tempfile.TemporaryDirectory(prefix="probe-bench-cli-") as tmp:
        work = Path(tmp)
        for i in range(cfg.runs):
            run = time_process([*cfg.command, "--help"], env)
            if run.returncode != 0:
                raise RuntimeError(f"probe-plan --help exited with {run.returncode}")
            res["runs"]["help"].append(asdict(run))
            progress(f"--help {i + 1}/{cfg.runs}: {run.wall_s:.2f} s")
        for i in range(cfg.runs):
            # A new name and an empty cache: nothing of an earlier run can be reused.
            part = work / f"new-part-{i}{cfg.part.suffix}"
            shutil.copyfile(cfg.part, part)
            cache = work / f"cache-{i}"
            cold = _plan_run(cfg, part, cache, work / "plan.json", env)
            res["runs"]["cold"].append(asdict(cold))
            progress(f"cold {i + 1}/{cfg.runs}: {cold.wall_s:.2f} s, {cold.nodes} nodes")
            cached = _plan_run(cfg, part, cache, work / "plan.json", env)
            res["runs"]["cached"].append(asdict(cached))
            progress(f"cached {i + 1}/{cfg.runs}: {cached.wall_s:.2f} s")
            if cold.from_cache or not cached.from_cache:
                raise RuntimeError("the cold run found a cached graph or the cached run built one")
        for i in range(cfg.install_runs):
            part = work / f"install-part-{i}{cfg.part.suffix}"
            shutil.copyfile(cfg.part, part)
            numba_cache = work / f"numba-{i}"
            run = _plan_run(
                cfg, part, work / f"install-cache-{i}", work / "plan.json",
                {**env, "NUMBA_CACHE_DIR": str(numba_cache)},
            )  # fmt: skip
            res["runs"]["install"].append(asdict(run))
            progress(f"first after installing {i + 1}/{cfg.install_runs}: {run.wall_s:.2f} s")
    res["machine"]["loadavg_end"] = tuple(round(x, 2) for x in os.getloadavg())
    return res


def _median(runs: list[dict], key: str) -> float:
    """Median of one figure over the processes (NaN without values)."""
    return summary_stats([r[key] for r in runs])["p50"]


def _span(runs: list[dict], key: str) -> str:
    """``median (min–max)`` of one figure over the processes."""
    st = summary_stats([r[key] for r in runs])
    if st["n"] == 0:
        return "–"
    return f"{st['p50']:.2f}" + ("" if st["n"] == 1 else f" ({st['min']:.2f}–{st['max']:.2f})")


def verdicts(res: dict) -> dict[str, bool]:
    """PASS (True) / MISS per target, on the median wall time to exit."""
    runs = res["runs"]
    return {
        "help": _median(runs["help"], "wall_s") <= TARGET_HELP_S,
        "cold": _median(runs["cold"], "wall_s") <= TARGET_COLD_S,
        "cached": _median(runs["cached"], "wall_s") <= TARGET_CACHED_S,
    }


def format_cli(res: dict) -> str:
    """The report: one row per figure, medians (min–max) over the processes, PASS/MISS."""
    runs, ok = res["runs"], verdicts(res)
    targets = {
        "help": (f"≤ {TARGET_HELP_S} s", pass_miss(ok["help"])),
        "cold": (f"≤ {TARGET_COLD_S} s", pass_miss(ok["cold"])),
        "cached": (f"≤ {TARGET_CACHED_S} s", pass_miss(ok["cached"])),
        "install": ("–", "–"),
    }
    labels = {
        "help": "`probe-plan --help`",
        "cold": "cold first plan of a new part (empty graph cache)",
        "cached": "the same query, graph cached",
        "install": "first plan after installing (numba's cache empty too)",
    }
    rows = []
    for key, label in labels.items():
        if not runs[key]:
            continue
        nodes = {r["nodes"] for r in runs[key]} - {None}
        rows.append(
            [
                label,
                str(len(runs[key])),
                _span(runs[key], "wall_s"),
                _span(runs[key], "answer_s"),
                _span(runs[key], "cpu_s"),
                f"{_median(runs[key], 'peak_rss_mib'):.0f}",
                ", ".join(fmt_int(n) for n in sorted(nodes)) or "–",
                *targets[key],
            ]
        )
    header = [
        "figure", "runs", "wall to exit [s]", "to the answer [s]", "CPU [s]",
        "peak RSS [MiB]", "graph nodes", "target", "",
    ]  # fmt: skip
    return (
        f"Part `{res['part']}` (copied under a new name for each cold run), goal "
        f"{res['goal']} from identity, `{' '.join(Path(c).name for c in res['command'])}`; "
        "medians (min–max) over separate processes.\n\n"
        + md_table(header, rows)
        + "\n\n"
        + machine_md(res["machine"])
    )


def add_cli_arguments(p) -> None:
    p.add_argument(
        "--object",
        default="cam",
        help="bundled part name or mesh file (default cam: 576 640 nodes at the defaults)",
    )
    p.add_argument("--runs", type=int, default=3, help="processes per figure (default 3)")
    p.add_argument(
        "--install-runs",
        type=int,
        default=1,
        help="processes for the first-plan-after-installing figure (default 1; 0 skips it)",
    )
    p.add_argument(
        "--output",
        type=Path,
        default=None,
        help="directory whose benchmarks.md receives the cli section (e.g. docs)",
    )
    p.add_argument("--json", type=Path, default=None, help="write every figure as JSON")


def main_cli(args, argv: Sequence[str], clock) -> int:
    """Run ``probe-bench cli`` from parsed arguments; exit status (0 also on MISS)."""
    from probe_planner.core.objects import bundled_object_names, bundled_object_path

    if args.runs < 1 or args.install_runs < 0:
        print("probe-bench cli: --runs must be ≥ 1 and --install-runs ≥ 0", file=sys.stderr)
        return 2
    if args.object in bundled_object_names():
        part = bundled_object_path(args.object)
    else:
        part = Path(args.object)
        if not part.is_file():
            print(f"probe-bench cli: no such mesh file: {part}", file=sys.stderr)
            return 2
    cfg = CliConfig(part=part, runs=args.runs, install_runs=args.install_runs)
    res = run_cli(cfg, clock)
    text = format_cli(res)
    print(text)
    if args.json:
        args.json.write_text(json.dumps(res, indent=1))
    if args.output is not None:
        stamp = time.strftime("%Y-%m-%d %H:%M")
        write_doc_section(
            args.output / "benchmarks.md",
            "cli",
            # Under the heading of docs/benchmarks.md that introduces it ("The command line as
            # a user meets it"), which the marked section does not repeat.
            f"Command: `probe-bench {' '.join(argv)}` ({stamp}).\n\n{text}\n",
        )
        clock(f"wrote {args.output / 'benchmarks.md'}")
    return 0
