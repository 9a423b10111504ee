#!/usr/bin/env bash
# A/B benchmark: one benchmark, the same arguments (so the same seeded pairs), the same
# machine, in one run, for a git ref and for this tree; prints every figure of both and
# their ratio (this tree / REF). Absolute times on a shared machine drift with its load;
# ratios from one run do not (docs/benchmarks.md, "A/B against a git ref").
#
#   scripts/bench-ab.sh [--rounds N] [--fresh] REF BENCH [ARGS...]
#
#   REF     any git commit-ish (main, HEAD~3, a hash)
#   BENCH   core | paper | reach | closed-loop   (probe-bench BENCH ARGS...)
#           load-planner | load-recorder         (probe-bench-load planner|recorder ARGS...)
#   --rounds N   alternate REF, this tree, REF, ... N times each; each figure is the median
#                over the rounds (default 1)
#   --fresh      rebuild REF's worktree and venv even if a previous run left them
#
# REF is checked out (detached) in a git worktree of its own,
# ${PROBE_BENCH_AB_DIR:-${TMPDIR:-/tmp}/probe-bench-ab/<tree>-<hash>}/ref, and set up there by its own
# scripts/setup.sh (its own .venv; pip's download cache is shared). The worktree is kept:
# the next A/B run checks its REF out in the same place, and setup.sh, idempotent, then
# redoes only what changed (seconds when the requirements and interfaces did not; the
# first time several minutes). --fresh removes it first; `git worktree remove --force DIR`
# drops it. Each side first runs a one-pair quick core benchmark, so that numba compiles
# its A* kernel before anything is timed. Reports, logs and the comparison land in a fresh
# directory under the same root, printed at the end.
#
# Example: scripts/bench-ab.sh main core         (the core benchmark, ~1 min per side)
#          scripts/bench-ab.sh --rounds 3 HEAD~1 core --quick
set -euo pipefail

repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
rounds=1
fresh=0
while [[ $# -gt 0 ]]; do
    case "$1" in
        --rounds) rounds="$2"; shift 2 ;;
        --fresh) fresh=1; shift ;;
        -h|--help) sed -n '2,25p' "$0"; exit 0 ;;
        *) break ;;
    esac
done
[[ $# -ge 2 ]] || { echo "usage: scripts/bench-ab.sh [--rounds N] [--fresh] REF BENCH [ARGS...]" >&2; exit 2; }
[[ "$rounds" =~ ^[1-9][0-9]*$ ]] || { echo "bench-ab: --rounds must be a positive integer" >&2; exit 2; }
ref="$1"
bench="$2"
shift 2
case "$bench" in
    core|paper|reach|closed-loop) cmd=(probe-bench "$bench") out_opt=--output ;;
    load-planner) cmd=(probe-bench-load planner) out_opt=--workdir ;;
    load-recorder) cmd=(probe-bench-load recorder) out_opt=--workdir ;;
    *) echo "bench-ab: unknown benchmark '$bench' (core, paper, reach, closed-loop, load-planner, load-recorder)" >&2; exit 2 ;;
esac

sha=$(git -C "$repo" rev-parse --verify --quiet "$ref^{commit}") \
    || { echo "bench-ab: '$ref' is not a commit of this repository" >&2; exit 2; }
# One root per working tree, so that two checkouts never share a REF worktree.
root="${PROBE_BENCH_AB_DIR:-${TMPDIR:-/tmp}/probe-bench-ab/$(basename "$repo")-$(printf %s "$repo" | sha256sum | cut -c1-8)}"
ref_tree="$root/ref"
mkdir -p "$root"
if [[ $fresh == 1 && -d "$ref_tree" ]]; then
    git -C "$repo" worktree remove --force "$ref_tree"
fi
if [[ ! -d "$ref_tree" ]]; then
    echo "[bench-ab] checking out $ref (${sha:0:12}) in $ref_tree"
    git -C "$repo" worktree add --detach "$ref_tree" "$sha" >/dev/null
else
    echo "[bench-ab] checking out $ref (${sha:0:12}) in $ref_tree (kept from an earlier run)"
    git -C "$ref_tree" checkout --quiet --force --detach "$sha"
fi
echo "[bench-ab] setting up $ref's venv (first time: a minute or two)"
bash "$ref_tree/scripts/setup.sh"
echo "[bench-ab] setting up this tree's venv"
bash "$repo/scripts/setup.sh"

run_dir=$(mktemp -d "$root/run-$(date +%Y%m%d-%H%M%S)-XXXX")
here=$(git -C "$repo" rev-parse --short HEAD)
[[ -z "$(git -C "$repo" status --porcelain --untracked-files=no)" ]] || here="$here+changes"
names="$ref,$here"

warm() {  # numba compiles (or loads) the A* kernel once per tree
    "$1/.venv/bin/probe-bench" core --quick --pairs 1 --output "$run_dir/warm-$2" \
        >"$run_dir/warm-$2.log" 2>&1 || echo "[bench-ab] warm-up of $2 failed (see $run_dir/warm-$2.log)"
}
warm "$ref_tree" ref
warm "$repo" new

ref_reports=()
new_reports=()
for ((r = 1; r <= rounds; r++)); do
    for side in ref new; do
        tree="$ref_tree"
        [[ $side == new ]] && tree="$repo"
        report="$run_dir/$side-$r.json"
        echo "[bench-ab] round $r/$rounds: $side: ${cmd[*]} $* ($(cut -d' ' -f1-3 /proc/loadavg) load)"
        if ! (cd "$tree" && ".venv/bin/${cmd[0]}" "${cmd[@]:1}" "$@" --json "$report" \
            "$out_opt" "$run_dir/$side-$r") >"$run_dir/$side-$r.log" 2>&1; then
            echo "[bench-ab] $side exited non-zero (log: $run_dir/$side-$r.log)" >&2
        fi
        [[ -f "$report" ]] || { echo "[bench-ab] no report from $side (log: $run_dir/$side-$r.log)" >&2; exit 1; }
        if [[ $side == ref ]]; then ref_reports+=("$report"); else new_reports+=("$report"); fi
    done
done

join() { local IFS=,; echo "$*"; }
{
    echo "A/B: ${cmd[*]} $* — $ref (${sha:0:12}) vs this tree ($here); load at the end: $(cut -d' ' -f1-3 /proc/loadavg) ($(nproc) CPUs)"
    echo
    "$repo/.venv/bin/python" -m probe_tools.bench_ab --names "$names" \
        "$(join "${ref_reports[@]}")" "$(join "${new_reports[@]}")"
} | tee "$run_dir/comparison.md"
echo "[bench-ab] reports, logs and comparison.md in $run_dir"
