#!/usr/bin/env bash
# Set up and run, from a fresh clone (Python >= 3.11 on PATH as python3, or $PYTHON):
#
#   ./run.sh train [key=value ...]   create .venv when missing, install wfjax (editable, with the test
#                                    tools), then train (default: WF-DCOB on the navigation maze)
#   ./run.sh test [pytest args ...]  the same set-up, then the test suite: python -m pytest -q -n 2 --dist loadgroup
#
# The install is skipped while .venv/.installed is newer than pyproject.toml.
set -euo pipefail
cd "$(dirname "$0")"

setup() {
    if [ ! -x .venv/bin/python ]; then
        "${PYTHON:-python3}" -m venv .venv
    fi
    if [ ! -f .venv/.installed ] || [ pyproject.toml -nt .venv/.installed ]; then
        .venv/bin/python -m pip install -q --upgrade pip
        .venv/bin/python -m pip install -e ".[dev]"
        touch .venv/.installed
    fi
}

cmd="${1:-}"
[ $# -gt 0 ] && shift
case "$cmd" in
    train) setup; exec .venv/bin/python scripts/train.py "$@" ;;
    test) setup; exec .venv/bin/python -m pytest -q -n 2 --dist loadgroup "$@" ;;
    *) echo "usage: ./run.sh train [key=value ...] | ./run.sh test [pytest args ...]" >&2; exit 2 ;;
esac
