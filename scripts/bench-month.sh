#!/usr/bin/env bash
# A month of rule-based control end to end (launcher + simulator + planner + recorder as
# processes, the embedded building, Chicago January), wall time over N runs: median and spread.
# Usage: scripts/bench-month.sh [runs=5]
set -euo pipefail
cd "$(dirname "$0")/.."
runs=${1:-5}
cargo build --release -q -p mb2c
exe=target/release/mb2c
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
times=()
for i in $(seq 1 "$runs"); do
  start=$(date +%s.%N)
  "$exe" run --quiet --out "$work/run$i.mcap" > "$work/out$i.txt" 2> "$work/err$i.txt"
  end=$(date +%s.%N)
  times+=("$(echo "$end - $start" | bc -l)")
done
printf '%s\n' "${times[@]}" | sort -n | awk -v n="$runs" '
  { t[NR] = $1 }
  END {
    med = (n % 2) ? t[(n + 1) / 2] : (t[n / 2] + t[n / 2 + 1]) / 2
    printf "month of rule-based control, %d runs: median %.3f s, min %.3f s, max %.3f s\n", n, med, t[1], t[n]
  }'
grep -E '^\S+\s+total' "$work/out1.txt" || true
