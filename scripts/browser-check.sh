#!/usr/bin/env bash
# The HTML report in headless Chromium: installs Debian's chromium (scripts/install-chromium.sh)
# and runs the ignored browser test of verify/tests/html_report.rs with its path. The test
# loads report.html from the file system, fails on any console error, failed load or
# network request, checks every figure rendered at a non-zero size, and saves screenshot.png
# into its report directory (target/tmp/html-report/).
set -euo pipefail
cd "$(dirname "$0")/.."

chromium=$(bash scripts/install-chromium.sh) || { echo "browser-check.sh: ERROR: Chromium could not be installed (above)" >&2; exit 1; }
# `--workspace`: the build of `cargo test --workspace` (the README's test command), so after
# it nothing recompiles (`-p verify` alone resolves other features and rebuilds the tree).
TWSBR_CHROMIUM="$chromium" cargo test --workspace --test html_report -- --include-ignored --nocapture
