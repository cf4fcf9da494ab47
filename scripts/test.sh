#!/usr/bin/env bash
# Set up everything the tests need on a fresh machine, then run the whole suite (slow tests too).
set -euo pipefail
cd "$(dirname "$0")/.."
# llama.cpp's default native build crashes on CPUs with AMX kernels; a portable build does not.
export CMAKE_ARGS="${CMAKE_ARGS:--DGGML_NATIVE=OFF}"
python3 -m pip install -q -e ".[local,dev]"
python3 -m pytest --runslow -q "$@"
