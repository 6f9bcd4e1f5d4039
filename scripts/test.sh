#!/usr/bin/env bash
# The project's test command: builds the package from scratch into a fresh virtualenv, then runs the
# Rust core's tests and the Python tests. Any failure (pytest's "no tests collected" included) fails it.
set -euo pipefail
cd "$(dirname "$0")/.."

cargo test --locked

venv=.venv-test
rm -rf "$venv"
python3 -m venv "$venv"
"$venv/bin/pip" install --quiet --upgrade pip
"$venv/bin/pip" install --quiet ".[test]"
"$venv/bin/python" -m pytest -q "$@"
