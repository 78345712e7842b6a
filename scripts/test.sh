#!/usr/bin/env bash
# Set up (if needed) and run the default test suite: .venv/bin/python -m pytest (extra args pass through,
# e.g. `bash scripts/test.sh -m slow` for the statistical runs).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
exec .venv/bin/python -m pytest -q "$@"
