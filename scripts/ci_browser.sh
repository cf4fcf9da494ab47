#!/usr/bin/env bash
# Debian's chromium for the viewer's headless-browser test (tests/evals/test_viewer.py); idempotent.
set -euo pipefail
command -v chromium >/dev/null || (apt-get update -qq && apt-get install -y -qq chromium)
