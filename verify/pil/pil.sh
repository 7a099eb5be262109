#!/usr/bin/env bash
# The whole MSP430 processor-in-the-loop run, as CI would do it:
# install the tools, test the host parts, build both firmware variants, run them in
# mspdebug's simulator, check bit-exactness, print the report. Extra arguments go to
# the runner (e.g. --vectors 256 --seed 0x1234 --json target/pil/report.json).
# Exit status non-zero on any failure. See README.md.
set -euo pipefail
cd "$(dirname "$0")"
./install-tools.sh
cargo test -q
cargo run -q -p pil-runner -- "$@"
