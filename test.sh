#!/usr/bin/env bash
# Tests: set up .venv if needed, then run the default (fast) test suite; pass pytest options through.
set -euo pipefail
cd "$(dirname "$0")"
scripts/ensure-venv.sh
exec .venv/bin/python -m pytest "$@"
