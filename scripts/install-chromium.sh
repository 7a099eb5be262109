#!/usr/bin/env bash
# Install Debian's headless-capable Chromium for the HTML report's browser test. Idempotent.
# Runs as root on Debian (apt-get), or with sudo if available. Prints the browser's path on
# stdout; fails with a clear message when it cannot be installed.
set -euo pipefail

die() { echo "install-chromium.sh: ERROR: $*" >&2; exit 1; }
log() { echo "install-chromium.sh: $*" >&2; }

if ! command -v chromium >/dev/null 2>&1; then
    SUDO=""
    if [[ "$(id -u)" != 0 ]]; then
        command -v sudo >/dev/null 2>&1 || die "chromium is missing and this is not root (and there is no sudo) to apt-get install it"
        SUDO=sudo
    fi
    command -v apt-get >/dev/null 2>&1 || die "chromium is missing and apt-get is unavailable; install Debian's chromium package by other means"
    export DEBIAN_FRONTEND=noninteractive
    log "installing chromium (Debian package)"
    $SUDO apt-get update -qq >&2 || die "apt-get update failed"
    $SUDO apt-get install -y -qq --no-install-recommends chromium >&2 \
        || die "apt-get install chromium failed (see above)"
    command -v chromium >/dev/null 2>&1 || die "apt-get installed chromium but no 'chromium' is on PATH"
fi
version=$(chromium --version 2>/dev/null) || die "chromium is installed but does not start (chromium --version failed)"
log "$version"
command -v chromium
