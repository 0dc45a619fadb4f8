#!/usr/bin/env bash
# The test command (README, `.ci/run`): installs what the suite needs, then runs it. Works on a
# fresh machine with only the Rust toolchain (Debian/Ubuntu, root or sudo for apt-get):
#
# 1. EnergyPlus for the `energyplus` backend's tests (scripts/setup-energyplus.sh; skipped when
#    MB2C_ENERGYPLUS_DIR already names an engine directory),
# 2. Chromium for the report's browser test (scripts/setup-browser.sh: Debian's package; skipped
#    when a Chromium is already there),
# 3. cargo-nextest (`cargo install --locked`), which gives every test a deadline
#    (.config/nextest.toml); if it cannot be installed, `cargo test` runs the same tests.
#
# Extra arguments go to the test runner, e.g. `scripts/test.sh -p mb2c-report`.
set -euo pipefail
cd "$(dirname "$0")/.."

log() { printf 'test.sh: %s\n' "$*" >&2; }

if [ -n "${MB2C_ENERGYPLUS_DIR:-}" ] && [ -e "$MB2C_ENERGYPLUS_DIR/libenergyplusapi.so" ]; then
    log "EnergyPlus at $MB2C_ENERGYPLUS_DIR"
else
    eval "$(scripts/setup-energyplus.sh | tail -n1)"
fi
export MB2C_ENERGYPLUS_DIR
eval "$(scripts/setup-browser.sh | tail -n1)"
export MB2C_CHROMIUM

if ! cargo nextest --version >/dev/null 2>&1; then
    log "installing cargo-nextest (cargo install --locked cargo-nextest)"
    cargo install --locked cargo-nextest >&2 || log "cargo-nextest could not be installed: falling back to cargo test"
fi
if cargo nextest --version >/dev/null 2>&1; then
    exec cargo nextest run --workspace "$@"
else
    exec cargo test --workspace "$@"
fi
