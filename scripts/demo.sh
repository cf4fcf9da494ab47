#!/usr/bin/env bash
# Set up on a fresh machine (a virtual environment, the locked versions), then run the main job:
# a small experiment with the random baseline and the embedded local model, ending in a plot
# under demo-out/.
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/setup.sh "local"
llmscaffold demo --out demo-out "$@"
