# Sourced by the scripts/setup-*.sh installers: messages prefixed with the installer's name
# ($setup_name), and commands run as root directly or through sudo.
log() { printf '%s: %s\n' "$setup_name" "$*" >&2; }
die() { printf '%s: error: %s\n' "$setup_name" "$*" >&2; exit 1; }

as_root() {
    if [ "$(id -u)" -eq 0 ]; then "$@"
    elif command -v sudo >/dev/null 2>&1; then sudo "$@"
    else die "need root (or sudo) to run: $*"
    fi
}
