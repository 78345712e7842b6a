#!/usr/bin/env bash
# Set up (if needed) and run the main job: simulate Experiment I at J=3 and learn it with ReSCAM
# (Algorithm 1: recognition, segmentation, concept learning, MI selection, LM update; G=20).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
exec .venv/bin/rescam demo "$@"
