#!/usr/bin/env bash
# Main job: set up .venv if needed, build every FMU into fmus/, then run the default scenario.
set -euo pipefail
cd "$(dirname "$0")"
scripts/ensure-venv.sh
.venv/bin/python build.py
mkdir -p results
.venv/bin/fmpy simulate fmus/OrbitPlant.fmu --stop-time 100 --output-interval 0.1 \
    --output-file results/OrbitPlant.csv
echo "wrote results/OrbitPlant.csv"
