#!/usr/bin/env bash
# Regenerate constraints.txt, the lock of tested versions: install the newest versions that
# pyproject.toml allows into a fresh virtual environment, write them down, then run the suite
# on exactly that environment (skip that with --no-test). Commit constraints.txt only if the
# suite passed.
set -euo pipefail
cd "$(dirname "$0")/.."
venv="$(mktemp -d "${TMPDIR:-/tmp}/llmscaffold-lock.XXXXXX")/venv"
python3 -m venv "$venv"
export CMAKE_ARGS="${CMAKE_ARGS:--DGGML_NATIVE=OFF}"
"$venv/bin/python" -m pip install -q --disable-pip-version-check -e ".[local,dev]"
{
    echo "# The lock of tested versions (a pip constraints file), for CPython $("$venv/bin/python" -c 'import sys; print(sys.version.split()[0])') on Linux."
    echo "# Regenerate with scripts/lock.sh; the README's two commands install through it."
    "$venv/bin/python" -m pip freeze --exclude-editable --disable-pip-version-check | LC_ALL=C sort -f
} > constraints.txt
echo "wrote constraints.txt ($(grep -vc '^#' constraints.txt) packages)"
if [[ "${1:-}" != "--no-test" ]]; then
    VIRTUAL_ENV="$venv" PATH="$venv/bin:$PATH" bash scripts/test.sh
fi
