#!/usr/bin/env bash
# Are two recordings the same apart from timing? Exports both with `mb2c recordings export --csv`,
# drops the wall-clock columns (log_time_ns, publish_time_ns, the planner's latency.*), and diffs
# every topic's CSV. Exit 0 and "identical" if equal; the differing lines otherwise.
#   scripts/compare-recordings.sh [--mb2c BIN] A.mcap B.mcap
set -euo pipefail
mb2c=mb2c
if [ "${1:-}" = --mb2c ]; then mb2c=$2; shift 2; fi
[ $# -eq 2 ] || { echo "usage: $0 [--mb2c BIN] A.mcap B.mcap" >&2; exit 2; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
strip() {
  awk -F, 'NR == 1 { for (i = 1; i <= NF; i++) drop[i] = ($i ~ /^(log_time_ns|publish_time_ns|latency\..*)$/) }
           { out = ""; for (i = 1; i <= NF; i++) if (!drop[i]) out = out (out == "" ? "" : ",") $i; print out }' "$1"
}
for side in a b; do
  file=$1; [ $side = b ] && file=$2
  "$mb2c" recordings export --csv "$work/$side" "$file" > /dev/null
  for csv in "$work/$side"/*.csv; do strip "$csv" > "$csv.cut"; done
done
status=0
topics_a=$(cd "$work/a" && ls *.csv | sort); topics_b=$(cd "$work/b" && ls *.csv | sort)
if [ "$topics_a" != "$topics_b" ]; then echo "topics differ: [$topics_a] vs [$topics_b]"; status=1; fi
for csv in $topics_a; do
  [ -f "$work/b/$csv" ] || continue
  rows=$(($(wc -l < "$work/a/$csv.cut") - 1))
  if cmp -s "$work/a/$csv.cut" "$work/b/$csv.cut"; then
    echo "${csv%.csv}: $rows rows identical"
  else
    echo "${csv%.csv}: differs"; diff "$work/a/$csv.cut" "$work/b/$csv.cut" | head -5; status=1
  fi
done
[ $status -eq 0 ] && echo identical
exit $status
