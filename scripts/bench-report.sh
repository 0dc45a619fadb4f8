#!/usr/bin/env bash
# Report generation time and size (target: under 1 s and 5 MB for a month's run), release build.
#
# Usage: scripts/bench-report.sh [REPORT ARGS…]
#   scripts/bench-report.sh runs/x/run.mcap --baseline runs/x/run.baseline.mcap   # e.g. the main job's month
#   scripts/bench-report.sh          # no arguments: records a rule-based month (Chicago, January) first
# Repeats `mb2c report` N times (N=7 by default) and prints the median and spread of the time
# mb2c reports for loading, rendering and writing, the process's wall time, and the file's size.
set -euo pipefail
cd "$(dirname "$0")/.."
runs=${N:-7}
cargo build --release -q -p mb2c
exe=target/release/mb2c
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
args=("$@")
if [ ${#args[@]} -eq 0 ]; then
    echo "recording a rule-based month (Chicago, January 1991) and its seed-2 twin as the baseline" >&2
    "$exe" run --controller rule-based --days 31 --quiet --out "$work/month.mcap" > /dev/null
    "$exe" run --controller rule-based --days 31 --seed 2 --quiet --out "$work/month2.mcap" > /dev/null
    args=("$work/month.mcap" --baseline "$work/month2.mcap")
fi
internal=()
wall=()
for i in $(seq 1 "$runs"); do
    start=$(date +%s.%N)
    line=$("$exe" report "${args[@]}" --out "$work/report.html" | grep '^report: ')
    end=$(date +%s.%N)
    internal+=("$(sed -E 's/.* ([0-9.]+) ms\)$/\1/' <<< "$line")")
    wall+=("$(echo "($end - $start) * 1000" | bc -l)")
done
stats() {
    sort -n | awk -v n="$runs" -v what="$1" '
      { t[NR] = $1 }
      END {
        med = (n % 2) ? t[(n + 1) / 2] : (t[n / 2] + t[n / 2 + 1]) / 2
        printf "%s, %d runs: median %.0f ms, min %.0f ms, max %.0f ms\n", what, n, med, t[1], t[n]
      }'
}
printf '%s\n' "${internal[@]}" | stats "report (load, render, write)"
printf '%s\n' "${wall[@]}" | stats "mb2c report process (wall)"
bytes=$(stat -c %s "$work/report.html")
awk -v b="$bytes" 'BEGIN { printf "report size: %d bytes (%.2f MB)\n", b, b / 1e6 }'
grep -o '<figure class="plot"' "$work/report.html" | wc -l | awk '{ print "plots: " $1 }'
echo "CPU: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //'), $(nproc) CPUs; load average: $(cut -d' ' -f1-3 /proc/loadavg)"
