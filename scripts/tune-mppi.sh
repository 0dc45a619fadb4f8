#!/usr/bin/env bash
# MPPI's σ, λ and noise correlation, one at a time around the defaults, on months that are never
# reported (Chicago March, Fresno November; the first DAYS days), through `mb2c frontier` so that
# each site-month's data and model are collected and trained once and every finished run is
# cached. Usage: scripts/tune-mppi.sh [WORK_DIR] [DAYS]   (runs at nice 19; prints one line per run)
set -euo pipefail
cd "$(dirname "$0")/.."
work=${1:-tune}
days=${2:-7}
mkdir -p "$work/scenarios"
exe=${MB2C:-target/release/mb2c}
[ -x "$exe" ] || cargo build --release -p mb2c
settings=(
  "default:"
  "lambda-0.5:lambda = 0.5"
  "sigma-0.5:sigma_c = 0.5"
  "corr-0.7:noise_correlation = 0.7"
  "lambda-0.1:lambda = 0.1"
  "sigma-1.5:sigma_c = 1.5"
  "corr-0.95:noise_correlation = 0.95"
)
for entry in "${settings[@]}"; do
  name=${entry%%:*}
  line=${entry#*:}
  file="$work/scenarios/$name.toml"
  printf '[controller.mppi]\n%s\n' "$line" > "$file"
  for site_month in chicago:3 fresno:11; do
    nice -n 19 "$exe" frontier --scenario "$file" --weather "${site_month%%:*}" --months "${site_month##*:}" \
      --days "$days" --families mb-enn-mppi --knob rho:4 --work "$work/runs" --out "$work/report-$name" --jobs 1 \
      | grep -E '^\[' | sed "s/^/$name /" || true
  done
done
