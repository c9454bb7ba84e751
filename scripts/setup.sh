#!/usr/bin/env bash
# Sets up .venv with the toolkit and its test tools. Idempotent; needs only python3 (>= 3.11).
set -euo pipefail
cd "$(dirname "$0")/.."
python=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
  "$python" -m venv .venv
fi
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -e '.[test,aero]'
# aniposelib (interop test of cameras.toml) declares opencv-contrib-python, which would replace
# the headless OpenCV: install it without its dependencies (the ones it imports are ours).
.venv/bin/python -m pip install --quiet --no-deps 'aniposelib==0.8.*' 'toml>=0.10'
