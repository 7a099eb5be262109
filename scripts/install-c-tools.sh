#!/usr/bin/env bash
# Install the C compilers, simulator and checker the C backend's checks need. Idempotent.
#   - clang (Debian's, with the MSP430 back end): 16-bit `int`, compile and link check
#   - gcc-avr, avr-libc: AVR (16-bit `int`, 8-bit CPU) builds
#   - simavr: runs the AVR builds
#   - cppcheck (with its MISRA C:2012 addon): the essential-type rules
# Runs as root on Debian (apt-get), or with sudo if available. Fails with a clear message
# when a tool cannot be installed.
set -euo pipefail

die() { echo "install-c-tools.sh: ERROR: $*" >&2; exit 1; }
log() { echo "install-c-tools.sh: $*" >&2; }

# tool on PATH -> Debian package that provides it
declare -A PACKAGE_OF=(
    [clang]=clang
    [avr-gcc]=gcc-avr
    [simavr]=simavr
    [cppcheck]=cppcheck
)
# avr-libc has no binary of its own: its header tells whether it is there.
AVR_LIBC_HEADER=/usr/lib/avr/include/avr/io.h

missing=()
for tool in clang avr-gcc simavr cppcheck; do
    command -v "$tool" >/dev/null 2>&1 || missing+=("${PACKAGE_OF[$tool]}")
done
[[ -f "$AVR_LIBC_HEADER" ]] || missing+=(avr-libc)

if ((${#missing[@]} == 0)); then
    log "all present"
else
    SUDO=""
    if [[ "$(id -u)" != 0 ]]; then
        command -v sudo >/dev/null 2>&1 || die "missing ${missing[*]} and not root (and no sudo) to apt-get install them"
        SUDO=sudo
    fi
    command -v apt-get >/dev/null 2>&1 || die "missing ${missing[*]} and apt-get is unavailable; install them by other means"
    export DEBIAN_FRONTEND=noninteractive
    log "installing ${missing[*]}"
    if ! $SUDO apt-get install -y --no-install-recommends "${missing[@]}" >/dev/null 2>&1; then
        log "apt-get install failed; running apt-get update and retrying"
        $SUDO apt-get update -qq || die "apt-get update failed (Debian mirror unreachable?)"
        $SUDO apt-get install -y --no-install-recommends "${missing[@]}" \
            || die "apt-get install ${missing[*]} failed (packages not in the configured Debian suites?)"
    fi
fi

for tool in clang avr-gcc simavr cppcheck; do
    command -v "$tool" >/dev/null 2>&1 || die "$tool is still not on PATH after installing ${PACKAGE_OF[$tool]}"
done
[[ -f "$AVR_LIBC_HEADER" ]] || die "avr-libc installed but $AVR_LIBC_HEADER is missing"
clang --print-targets 2>/dev/null | grep -q msp430 || die "this clang has no MSP430 back end"
misra_addon=""
for candidate in /usr/lib/*/cppcheck/addons/misra.py /usr/share/cppcheck/addons/misra.py; do
    [[ -f "$candidate" ]] && misra_addon="$candidate"
done
[[ -n "$misra_addon" ]] || die "cppcheck's MISRA addon (addons/misra.py) is missing"
log "clang: $(clang --version | head -1)"
log "avr-gcc: $(avr-gcc --version | head -1)"
log "simavr: $(simavr --help 2>&1 | head -1 || true)"
log "cppcheck: $(cppcheck --version)"
log "ok"
