#!/usr/bin/env bash
# The C backend's checks that need tools beyond the host compiler: clang for MSP430
# (16-bit int, compile and link), avr-gcc + simavr (16-bit int on an 8-bit CPU, bit-exact
# runs), cppcheck's MISRA C:2012 addon, and the code sizes. Installs the tools first
# (scripts/install-c-tools.sh) and fails if any is missing. The host-compiler checks run
# in `cargo test` (codegen/tests/c_host.rs).
#   TWSBR_C_VECTORS   vectors per module (default 10 000)
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-c-tools.sh
# `--workspace`: the build of `cargo test --workspace`, reused as it is (see browser-check.sh).
TWSBR_C_TOOLS=1 cargo test --workspace --test c_targets -- --ignored --nocapture --test-threads=1

# Every bundled robot's C (modules and Balancer) builds warning-free with the host flags
# and with clang for MSP430 (16-bit int). The checks above run the bundled spec's.
host_flags=(-std=c99 -Wall -Wextra -Wconversion -Wsign-conversion -pedantic -Werror)
for spec in model-spec/robots/*.toml; do
    out=$(mktemp -d)
    cargo run --release -q -- generate "$spec" --lang c --out "$out" > /dev/null
    for source in "$out"/*.c; do
        cc "${host_flags[@]}" -O2 -c "$source" -o "$out/host.o"
        clang --target=msp430 -O2 -ffreestanding "${host_flags[@]}" -c "$source" -o "$out/msp430.o"
        echo "$spec: $(basename "$source") builds warning-free on the host and for MSP430 (clang)"
    done
    rm -rf "$out"
done
