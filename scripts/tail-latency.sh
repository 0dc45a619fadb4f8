#!/usr/bin/env bash
# Decision latency in a real month with weekly in-situ retraining (the `plan` topic, release
# build): MB2C over January (the default job: collect, train, MPPI K = 1000, H = 20 over the
# predictor, the trainer retraining weekly), then the plan latencies split by whether a
# retraining was running (same run, same load), with the CPU, the load and the FMA peak beside.
# Target: p99 <= 1.5 x p50. Finished cases are kept (a re-run with the same OUT_DIR skips them).
# The machine's CPU time (steal included) is sampled every 20 ms beside each run, so that slow
# decisions can be set against the hypervisor's steal time.
# Usage: [MODES="idle normal"] scripts/tail-latency.sh [OUT_DIR] [runs=1] [extra `mb2c run` args...]
# Modes: idle (as shipped: the retraining in the idle scheduling class, four rollout shares per
# thread), normal (the trainer at normal priority), partsN (each rollout cut into N shares per
# thread, e.g. parts1, the default before 2026-12-23, or parts8).
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-$(mktemp -d)}
runs=${2:-1}
shift $(( $# > 2 ? 2 : $# )) || true
mkdir -p "$out"
cargo build --release -q -p mb2c --bin mb2c --example plan_latency
exe=target/release/mb2c
{
  grep -m1 'model name' /proc/cpuinfo
  echo "cores: $(nproc)"
  if [ -x ../shared/tools/fma-peak ]; then ../shared/tools/fma-peak || true; fi
} | tee "$out/machine.txt"
# Each repetition runs the month once per mode, interleaved.
for i in $(seq 1 "$runs"); do
  for mode in ${MODES:-idle normal}; do
    tag="$mode$i"
    [ -s "$out/latency-$tag.txt" ] && { echo "kept: $out/latency-$tag.txt"; continue; }
    echo "load before $tag: $(cat /proc/loadavg)" | tee -a "$out/machine.txt"
    prio=""; parts=""
    case $mode in
      idle) ;;
      normal) prio=normal ;;
      parts[1-9]*) parts=${mode#parts} ;;
      *) echo "unknown mode $mode (idle, normal, partsN)" >&2; exit 2 ;;
    esac
    scripts/lib/cpu-sampler.sh "$out/cpu-$tag.txt" &
    sampler=$!
    MB2C_TRAINER_PRIORITY=$prio MB2C_ROLLOUT_PARTS_PER_THREAD=$parts "$exe" run --quiet --no-baseline \
      --out "$out/month-$tag.mcap" "$@" > "$out/run-$tag.txt" 2> "$out/run-$tag.err" || { kill $sampler; exit 1; }
    kill $sampler
    echo "load after $tag: $(cat /proc/loadavg)" | tee -a "$out/machine.txt"
    target/release/examples/plan_latency "$out/month-$tag.mcap" --cpu "$out/cpu-$tag.txt" | tee "$out/latency-$tag.txt"
  done
done
