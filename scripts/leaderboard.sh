#!/usr/bin/env bash
# Regenerate the published leaderboard (docs/leaderboard.*): the reference policies on every item of
# every generated suite, and both embedded models in generate, score and SayCan form on a stratified
# sample of each suite (LEADERBOARD_ITEMS, default 100). Answers are cached in the store
# (LEADERBOARD_DB, default leaderboard.db), so a second run asks nothing and an interrupted one resumes.
# Usage: scripts/leaderboard.sh [MODEL ...]   (default: local/smollm2 local/gemma3-270m)
set -euo pipefail
cd "$(dirname "$0")/.."
source scripts/setup.sh "local"
db="${LEADERBOARD_DB:-leaderboard.db}"
items="${LEADERBOARD_ITEMS:-100}"
out="${LEADERBOARD_OUT:-bench-results/leaderboard}"
models=("$@")
[[ ${#models[@]} -gt 0 ]] || models=(local/smollm2 local/gemma3-270m)
refs=$(python -c "from llmscaffold.evals.bench.references import reference_names; print(','.join(reference_names()))")
start=$(date +%s)
step() {  # one bench, timed; a failure stops the script (what is stored stays)
    local t0; t0=$(date +%s)
    echo "== llmscaffold bench generated $*" >&2
    llmscaffold bench generated --db "$db" --no-plot "$@" > /dev/null
    echo "   $(( $(date +%s) - t0 )) s" >&2
}
# reference policies and feasibility alone (no model): every item
step --models "$refs,feasible" --out "$out/reference"
for m in "${models[@]}"; do  # generate rows, 'M [score]' rows and 'saycan/M' rows, on the same sample
    step --models "$m,saycan/$m" --choice generate,score --items "$items" --out "$out/${m//\//-}"
done
python -m llmscaffold.evals.bench.leaderboard_publish --db "$db" --out docs
echo "leaderboard regenerated in $(( $(date +%s) - start )) s (store $db)" >&2
