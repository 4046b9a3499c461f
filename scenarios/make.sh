#!/bin/sh
# Regenerate every scenario file, scenarios/summary.json, the numbers in README.md and the
# plots: creates scenarios/.venv (pinned requirements) on first use.
# Usage: scenarios/make.sh [generate.py options, e.g. --only s1-severe-stall]
set -eu
cd "$(dirname "$0")"
PY="${PYTHON:-python3}"
if [ ! -x .venv/bin/python ]; then
    "$PY" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --disable-pip-version-check -r requirements.txt
exec .venv/bin/python generate.py "$@"
