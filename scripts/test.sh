#!/usr/bin/env bash
# Set up everything the tests need on a fresh machine (a virtual environment, the locked
# versions), then run the whole suite, slow physics and embedded-model tests included.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/setup.sh "local,dev"
python -m pytest --runslow -q "$@"
