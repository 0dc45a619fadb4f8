#!/usr/bin/env bash
# PPO's hyper-parameters, one at a time around Stable-Baselines3's defaults, on months that are
# never reported (Chicago March, Fresno November: PPO trains in the 60 days before each), through
# `mb2c learning-curve --methods ppo` so that every finished run is cached (a re-run only runs what
# is new). Writes WORK_DIR/summary.md: per setting and site the best and the last evaluation, the
# last one's electricity and violations. Usage: scripts/tune-ppo.sh [WORK_DIR] [STEPS] [SETTING…]
# (runs at nice 19; SETTING is NAME:FLAGS, e.g. "lr-1e-3:--ppo-learning-rate 1e-3"; without any,
# the list below).
set -euo pipefail
cd "$(dirname "$0")/.."
work=${1:-tune-ppo}
steps=${2:-1000000}
shift $(( $# < 2 ? $# : 2 ))
exe=${MB2C:-target/release/mb2c}
[ -x "$exe" ] || cargo build --release -p mb2c
settings=("$@")
if [ ${#settings[@]} -eq 0 ]; then
  settings=(
    "default:"
    "lr-1e-4:--ppo-learning-rate 1e-4"
    "lr-1e-3:--ppo-learning-rate 1e-3"
    "n-steps-512:--ppo-n-steps 512"
    "gamma-0.98:--ppo-gamma 0.98"
    "gamma-0.995:--ppo-gamma 0.995"
    "batch-256:--ppo-batch-size 256"
    "clip-0.1:--ppo-clip-range 0.1"
    "ent-0.01:--ppo-ent-coef 0.01"
    "log-std--1:--ppo-log-std-init -1"
    "epochs-5:--ppo-epochs 5"
  )
fi
mkdir -p "$work"
summary="$work/summary.md"
[ -e "$summary" ] || {
  echo "| setting | site-month | best reward (steps) | last reward | last HVAC el. kWh | last viol. % | last PMV·h |"
  echo "|---|---|---|---:|---:|---:|---:|"
} > "$summary"
for entry in "${settings[@]}"; do
  name=${entry%%:*}
  flags=${entry#*:}
  for site_month in chicago:3 fresno:11; do
    site=${site_month%%:*}
    month=${site_month##*:}
    out="$work/out-$name-$site"
    # shellcheck disable=SC2086 # the flags are words
    nice -n 19 "$exe" learning-curve --methods ppo --weather "$site" --month "$month" --ppo-steps "$steps" \
      $flags --cache "$work/cache" --out "$out" --quiet > "$out.log" 2>&1 || { echo "$name $site: failed (see $out.log)"; continue; }
    md="$out/learning-curve.md"
    best=$(grep -m1 -E '^\| PPO \| – \| [0-9]+ \| ' "$md" | cut -d'|' -f5 | xargs)
    last=$(grep -E '^\| PPO \| – \| [0-9]+ \| [0-9.]+ \| ' "$md" | tail -n1)
    IFS='|' read -r _ _ _ _ _ reward _ kwh viol pmvh _ <<< "$last"
    row="| $name | $site $(printf %02d "$month") | $best | $(echo $reward) | $(echo $kwh) | $(echo $viol) | $(echo $pmvh) |"
    grep -qF "| $name | $site $(printf %02d "$month") |" "$summary" || echo "$row" >> "$summary"
    echo "$row"
  done
done
