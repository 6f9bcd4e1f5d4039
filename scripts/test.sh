#!/usr/bin/env bash
# The project's test command. From a clean checkout it builds the source distribution, builds a wheel
# from that sdist (the path a Jetson user's `pip install` takes), installs the wheel into a fresh
# virtualenv, then runs the Rust core's tests and the Python tests. Any failure fails it, pytest's
# "no tests collected" (exit 5) included.
set -euo pipefail
cd "$(dirname "$0")/.."

cargo test --locked

venv=.venv-test
dist=dist/test
rm -rf "$venv" "$dist"
python3 -m venv "$venv"
"$venv/bin/pip" install --quiet --upgrade pip maturin
"$venv/bin/maturin" sdist --out "$dist"
sdist=$(ls "$dist"/afdsc-*.tar.gz)
"$venv/bin/pip" wheel --quiet --no-deps "$sdist" --wheel-dir "$dist"
wheel=$(ls "$dist"/afdsc-*.whl)
echo "built $sdist -> $wheel"
"$venv/bin/pip" install --quiet "${wheel}[test]"
# run from the tests folder's parent but import the installed wheel, not python/ in the checkout
"$venv/bin/python" -c "import afdsc, sys; assert 'site-packages' in afdsc.__file__, afdsc.__file__; print('afdsc', afdsc.__version__, 'from', afdsc.__file__)"
"$venv/bin/python" -m pytest -q "$@"
