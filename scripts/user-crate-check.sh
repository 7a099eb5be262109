#!/usr/bin/env bash
# The example user crate (examples/my-robot-firmware: its own workspace, the firmware from
# its own spec through `firmware!`): builds in dev and release with no warning at all, and
# regenerates on the next `cargo build` after its spec changes. Fails on any warning.
#
# Usage: user-crate-check.sh [dev] [release]   (default: both). Each profile compiles the
# whole pipeline once for the host (the proc-macro's dependencies, at opt-level 3), several
# minutes on a 2-core machine; `.ci/run` checks release only to stay in its time budget.
set -euo pipefail
cd "$(dirname "$0")/../examples/my-robot-firmware"

die() { echo "user-crate-check.sh: ERROR: $*" >&2; exit 1; }

build() { # profile flag ("" or --release), log file
    local started=$SECONDS
    cargo build --locked $1 --message-format=short >"$2" 2>&1 || { cat "$2" >&2; die "cargo build $1 failed"; }
    echo "cargo build $1: $((SECONDS - started)) s"
}

profiles=("$@")
[ ${#profiles[@]} -gt 0 ] || profiles=(dev release)
for profile in "${profiles[@]}"; do
    case "$profile" in
        dev) flag="" ;;
        release) flag="--release" ;;
        *) die "unknown profile '$profile' (dev or release)" ;;
    esac
    log=$(mktemp)
    build "$flag" "$log"
    # cargo replays the warnings of cached crates, so a warm build still shows them.
    if grep -E '(^|: )warning' "$log"; then
        die "cargo build $flag of the example crate warned (above)"
    fi
    # Touching the spec must rerun the macro and rebuild the crate, and nothing else.
    touch my_robot.toml
    build "$flag -v" "$log"
    grep -q -- "--crate-name my_robot_firmware" "$log" || die "touching the spec did not regenerate the firmware ($flag)"
    if grep -E "Compiling (codegen|design|model-spec)" "$log"; then
        die "a spec edit recompiled the pipeline ($flag)"
    fi
    rm -f "$log"
done
echo "user-crate-check.sh: the example crate builds warning-free (${profiles[*]}) and regenerates on a spec edit"
