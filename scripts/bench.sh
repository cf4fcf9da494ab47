#!/usr/bin/env bash
# Run every benchmark in bench/ and print one table: script, figure, floor, measured, pass/fail.
# Exits non-zero when a figure misses its floor. Options (bench/run_all.py --help):
#   --quick                 a smoke run of every script (the default is the full, honest run)
#   --only decision,runtime run only these scripts
#   --floor NAME=VALUE      override a floor, e.g. --floor runtime.runner_steps_per_s=1e9 (the gate fails)
#   --out DIR               keep each script's log and JSON result
# Sets up as ./scripts/test.sh does (the active virtual environment or .venv, through the lock);
# PYTHON=/path/to/python skips the set-up and runs with that interpreter.
set -euo pipefail
cd "$(dirname "$0")/.."
if [[ -n "${PYTHON:-}" ]]; then
    exec "$PYTHON" bench/run_all.py "$@"
fi
source scripts/setup.sh "local,dev"
exec python bench/run_all.py "$@"
