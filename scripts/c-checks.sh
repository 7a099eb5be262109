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
