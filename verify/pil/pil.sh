#!/usr/bin/env bash
# The whole MSP430 processor-in-the-loop run, as CI does it: `twsbr pil [SPEC]` from the
# repository root (it generates the spec's firmware into twsbr's cache, installs the
# tools, tests the host parts, builds, simulates, checks and reports; see README.md).
# Arguments go to `twsbr pil` (e.g. a spec, --vectors 256, --json).
set -euo pipefail
cd "$(dirname "$0")/../.."
exec cargo run --release -q -- pil "$@"
