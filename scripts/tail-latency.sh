#!/usr/bin/env bash
# Decision latency in a real month with weekly in-situ retraining (the `plan` topic, release
# build): MB2C over January (the default job: collect, train, MPPI K = 1000, H = 20 over the
# predictor, the trainer retraining weekly), then the plan latencies split by whether a
# retraining was running (same run, same load), with the CPU, the load and the FMA peak beside.
# Target: p99 <= 1.5 x p50. Usage: scripts/tail-latency.sh [OUT_DIR] [runs=1] [extra `mb2c run` args...]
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
for i in $(seq 1 "$runs"); do
  echo "load before run $i: $(cat /proc/loadavg)" | tee -a "$out/machine.txt"
  "$exe" run --quiet --no-baseline --out "$out/month$i.mcap" "$@" > "$out/run$i.txt" 2> "$out/run$i.err"
  echo "load after run $i: $(cat /proc/loadavg)" | tee -a "$out/machine.txt"
  target/release/examples/plan_latency "$out/month$i.mcap" | tee "$out/latency$i.txt"
done
