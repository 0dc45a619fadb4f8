#!/usr/bin/env bash
# Fuzz every parser of outside input (scenario TOML, EPW, epJSON, recordings, model files, bus
# messages) with mutations of valid seeds. Arguments go to mb2c-fuzz, e.g.
#   scripts/fuzz.sh --inputs 1000000 --seconds 600 --targets epw,recording --seed 7
# Failing inputs are saved under target/fuzz-crashes/<target>/. If the process dies by a signal
# (an abort: a failed allocation, a stack overflow), the input that did it is reported.
set -uo pipefail
cd "$(dirname "$0")/.."
crashes=target/fuzz-crashes
cargo build --release -q -p mb2c-fuzz || exit 1
nice -n 19 target/release/mb2c-fuzz --crashes "$crashes" "$@"
status=$?
if [ $status -gt 1 ]; then
  for f in "$crashes"/*/current.bin; do
    [ -e "$f" ] || continue
    keep="$(dirname "$f")/abort-$(sha256sum "$f" | cut -c1-16).bin"
    mv "$f" "$keep"
    echo "aborted (status $status) on $keep"
  done
fi
exit $status
