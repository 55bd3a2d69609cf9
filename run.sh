#!/usr/bin/env bash
# Main job: set up .venv if needed, build fmus/ and ssp/, run the default scenario (maintenance,
# proposed law, 2 orbits) through the Gauss-Seidel master into a new folder results/<run>_<time>/
# (docs/command-line.md). Arguments go to the run, e.g. ./run.sh --orbits 0.2
set -euo pipefail
cd "$(dirname "$0")"
scripts/ensure-venv.sh
.venv/bin/python build.py
.venv/bin/python -m emff_system run ssp/EmffProposed.ssp --scenario maintenance "$@"
