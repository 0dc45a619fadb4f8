#!/usr/bin/env bash
# Installs the headless browser of the report's browser test (tests/tests/report_browser.rs):
# Debian's/Ubuntu's `chromium` package (a browser downloaded by a test tool cannot be reached from
# every machine, and the distribution's is updated with the system). Idempotent: when a Chromium
# is already there (MB2C_CHROMIUM, or chromium/chromium-browser on PATH) it only reports it.
#
# Prints `export MB2C_CHROMIUM=...` on its last line, so `eval "$(scripts/setup-browser.sh | tail -n1)"`
# also works.
set -euo pipefail

setup_name=setup-browser
# shellcheck source=lib/setup-common.sh
. "$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)/lib/setup-common.sh"

find_chromium() {
    if [ -n "${MB2C_CHROMIUM:-}" ] && [ -x "$MB2C_CHROMIUM" ]; then echo "$MB2C_CHROMIUM"; return 0; fi
    for name in chromium chromium-browser; do
        if command -v "$name" >/dev/null 2>&1; then command -v "$name"; return 0; fi
    done
    return 1
}

if browser=$(find_chromium); then
    log "Chromium at $browser"
else
    command -v apt-get >/dev/null 2>&1 || die "no Chromium found and apt-get is not available: install Chromium and set MB2C_CHROMIUM"
    log "installing chromium with apt-get (about 100 MB)"
    # Only refresh the package lists when the package is unknown (a fresh container has none).
    if ! apt-cache show chromium >/dev/null 2>&1; then
        as_root apt-get update -qq
    fi
    as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >&2
    browser=$(find_chromium) || die "chromium was installed but is not on PATH"
fi
# The version line proves the binary starts (its libraries are all there).
version=$("$browser" --version 2>/dev/null | head -n1) || die "$browser does not start"
log "$version"
echo "export MB2C_CHROMIUM=$browser"
