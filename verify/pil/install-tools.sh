#!/usr/bin/env bash
# Install what the MSP430 processor-in-the-loop (PIL) harness needs. Idempotent.
#   - nightly toolchain components: rust-src (for -Zbuild-std=core), llvm-tools (llvm-size, llvm-nm)
#   - mspdebug (Debian package) for its MSP430 simulator
# Runs as root on Debian (apt-get), or with sudo if available.
set -euo pipefail

die() { echo "install-tools.sh: ERROR: $*" >&2; exit 1; }
log() { echo "install-tools.sh: $*" >&2; }

TOOLCHAIN="${PIL_TOOLCHAIN:-nightly}"

command -v rustup >/dev/null 2>&1 || die "rustup not found on PATH; the PIL harness needs rustup with a '$TOOLCHAIN' toolchain."

if ! rustup toolchain list | grep -q "^${TOOLCHAIN}"; then
    log "toolchain '$TOOLCHAIN' not installed; trying 'rustup toolchain install $TOOLCHAIN --profile minimal'"
    rustup toolchain install "$TOOLCHAIN" --profile minimal \
        || die "cannot install the '$TOOLCHAIN' toolchain (rustup failed; is the rustup dist server reachable?)"
fi

SYSROOT="$(rustc +"$TOOLCHAIN" --print sysroot)" || die "rustc +$TOOLCHAIN does not run"
HOST="$(rustc +"$TOOLCHAIN" -vV | sed -n 's/^host: //p')"
BIN="$SYSROOT/lib/rustlib/$HOST/bin"

if [[ -d "$SYSROOT/lib/rustlib/src/rust/library/core" && -x "$BIN/llvm-size" && -x "$BIN/llvm-nm" ]]; then
    log "rust-src and llvm-tools already present for $TOOLCHAIN"
else
    log "adding rust-src and llvm-tools to $TOOLCHAIN"
    rustup component add rust-src llvm-tools --toolchain "$TOOLCHAIN" \
        || die "'rustup component add rust-src llvm-tools --toolchain $TOOLCHAIN' failed (components unavailable for this nightly, or no network to the rustup dist server)"
fi
[[ -x "$BIN/gcc-ld/ld.lld" ]] || die "linker $BIN/gcc-ld/ld.lld missing from the $TOOLCHAIN toolchain (needed to link msp430 ELF)"
[[ -x "$BIN/llvm-size" ]] || die "llvm-size missing under $BIN after installing llvm-tools"

if command -v mspdebug >/dev/null 2>&1; then
    log "mspdebug already installed: $(command -v mspdebug)"
else
    SUDO=""
    if [[ "$(id -u)" != 0 ]]; then
        command -v sudo >/dev/null 2>&1 || die "mspdebug is missing and we are not root (and no sudo) to apt-get install it"
        SUDO=sudo
    fi
    command -v apt-get >/dev/null 2>&1 || die "mspdebug is missing and apt-get is unavailable; install mspdebug (>= 0.22) by other means"
    export DEBIAN_FRONTEND=noninteractive
    if ! $SUDO apt-get install -y --no-install-recommends mspdebug >/dev/null 2>&1; then
        log "apt-get install failed; running apt-get update and retrying"
        $SUDO apt-get update -qq || die "apt-get update failed (Debian mirror unreachable?)"
        $SUDO apt-get install -y --no-install-recommends mspdebug \
            || die "apt-get install mspdebug failed (package not in the configured Debian suites?)"
    fi
    command -v mspdebug >/dev/null 2>&1 || die "mspdebug installed but not on PATH"
fi
log "mspdebug: $(mspdebug --version 2>&1 | head -1)"
log "ok: toolchain=$TOOLCHAIN sysroot=$SYSROOT"
