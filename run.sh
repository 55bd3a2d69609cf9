#!/usr/bin/env bash
# Main job: set up .venv if needed, build fmus/ and ssp/, run the default scenario (maintenance,
# proposed law, 2 orbits) through the Gauss-Seidel master and write its CSV and plot to results/.
set -euo pipefail
cd "$(dirname "$0")"
scripts/ensure-venv.sh
.venv/bin/python build.py
.venv/bin/python -m emff_system run ssp/EmffProposed.ssp --scenario maintenance "$@"
