#!/usr/bin/env bash
# A/B of one benchmark between an earlier revision and the working tree, interleaved in the
# same session (these VMs share their host: a before-run on Monday and an after-run on Tuesday
# compare two machines, not two revisions).
#
# Usage: scripts/bench-ab.sh REV PACKAGE BENCH [ROUNDS=3] [-- BENCH ARGS…]
#   scripts/bench-ab.sh 787356d mb2c-e2e decision_latency 3 -- --only-default --decisions 200
#
# Builds BENCH of PACKAGE at REV (in a git worktree under target/ab/, sharing this tree's target
# directory, so only the workspace's own crates are rebuilt) and here, then runs
# before, after, before, after, … ROUNDS times each, with the CPU, the load and the FMA peak
# beside (`../shared/tools/fma-peak` where it exists: once before, and after every run). Each
# run's output is kept in target/ab/out-<rev>[-hog<CPU>]/ (a stop loses nothing finished).
# HOG=CPU runs a busy loop pinned to that CPU during every run: a core the host takes half away,
# as a neighbour on a shared host does.
set -euo pipefail
cd "$(dirname "$0")/.."
[ $# -ge 3 ] || { echo "usage: $0 REV PACKAGE BENCH [ROUNDS] [-- ARGS…]" >&2; exit 2; }
rev=$(git rev-parse --short "$1"); package=$2; bench=$3; shift 3
rounds=3
if [ $# -gt 0 ] && [ "$1" != "--" ]; then rounds=$1; shift; fi
[ "${1:-}" = "--" ] && shift
here=$(pwd)
tree=$here/target/ab/$rev
out=$here/target/ab/out-$rev${HOG:+-hog$HOG}
mkdir -p "$out"
[ -d "$tree" ] || git worktree add --detach "$tree" "$rev" > /dev/null

# The executable cargo built for BENCH, from its JSON messages. The two trees share one target
# directory and their crates the same hashes, and cargo checks freshness against the sources of the
# tree it built last, so it would hand one tree's build out as the other's: touching the sources of
# both makes it rebuild the workspace's crates (not the registry's) from the tree asked for.
executable() {
    find "$tree" -name '*.rs' -exec touch {} +
    find "$here" -path "$here/target" -prune -o -name '*.rs' -exec touch {} +
    (cd "$1" && CARGO_TARGET_DIR=$here/target cargo bench -q -p "$package" --bench "$bench" --no-run \
        --message-format json) |
        grep '"executable":"' | grep "\"name\":\"$bench\"" | sed -E 's/.*"executable":"([^"]+)".*/\1/' | tail -1
}
# Both builds share the target directory and can land on the same file name (the package's hash does
# not depend on where its sources are), so each is copied away as soon as it is built.
built=$(executable "$tree")
[ -x "$built" ] || { echo "no bench executable for $rev ('$built')" >&2; exit 1; }
before=$out/$bench-$rev
cp "$built" "$before"
built=$(executable "$here")
[ -x "$built" ] || { echo "no bench executable for the working tree ('$built')" >&2; exit 1; }
after=$out/$bench-working-tree
cp "$built" "$after"
cmp -s "$before" "$after" && echo "warning: $rev and the working tree built the same executable" >&2
{
    echo "before: $rev ($before)"
    echo "after: working tree of $(git rev-parse --short HEAD) ($after)"
    grep -m1 'model name' /proc/cpuinfo
    echo "cores: $(nproc)"
    if [ -x ../shared/tools/fma-peak ]; then ../shared/tools/fma-peak || true; fi
} | tee "$out/machine.txt"
hog=""
trap '[ -n "$hog" ] && kill "$hog" 2> /dev/null' EXIT
for i in $(seq 1 "$rounds"); do
    for side in before after; do
        log=$out/$side-$i.txt
        [ -s "$log" ] && { echo "kept: $log"; continue; }
        exe=$before; [ $side = after ] && exe=$after
        echo "load before $side $i: $(cat /proc/loadavg)" | tee -a "$out/machine.txt"
        if [ -n "${HOG:-}" ]; then
            taskset -c "$HOG" sh -c 'while :; do :; done' &
            hog=$!
        fi
        (cd "$here/target/release" && "$exe" --bench "$@") > "$log.part" 2>&1
        if [ -n "$hog" ]; then kill "$hog"; hog=""; fi
        # The FMA peak right after each run: the floor of that run's figures (the host's share of
        # the FMA units moves between runs on these VMs).
        if [ -x ../shared/tools/fma-peak ]; then
            echo "fma-peak after $side $i:" >> "$log.part"
            ../shared/tools/fma-peak >> "$log.part" 2>&1 || true
        fi
        mv "$log.part" "$log"
        echo "== $side $i" && cat "$log"
    done
done
echo "outputs in $out"
