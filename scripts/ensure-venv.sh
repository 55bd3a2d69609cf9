#!/usr/bin/env bash
# Create .venv and install the project with its test extra, once (re-run when pyproject.toml changes).
# Says what it does: installing takes about a minute on a first run (downloads numpy, scipy, numba,
# matplotlib, FMPy, pythonfmu, ...), nothing afterwards.
set -euo pipefail
cd "$(dirname "$0")/.."
stamp=.venv/.installed
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ]; then
    start=$SECONDS
    if [ -f "$stamp" ]; then
        echo "ensure-venv: pyproject.toml changed: reinstalling the project into .venv" >&2
    else
        echo "ensure-venv: first run: creating .venv and installing the project and its dependencies" \
             "(about 1 min; pip's log in .venv/install.log)" >&2
    fi
    python3 -m venv .venv
    if ! { .venv/bin/python -m pip install --upgrade pip \
           && .venv/bin/python -m pip install --progress-bar off -e ".[test]"; } > .venv/install.log 2>&1; then
        tail -n 20 .venv/install.log >&2
        echo "ensure-venv: installing failed (the end of .venv/install.log above)" >&2
        exit 1
    fi
    touch "$stamp"
    echo "ensure-venv: .venv ready ($((SECONDS - start)) s)" >&2
fi
