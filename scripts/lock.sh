#!/usr/bin/env bash
# Regenerate the lock files the README's two set-up commands install from:
#   requirements/main.lock  what `mapcomplete demo` needs (the package's dependencies: the light,
#                           torch-free install) and what the package is built with (build.in)
#   requirements/test.lock  that plus the `test` extra (train + ros2 + the tools: what CI installs)
# Both are uv's pip-compatible output with sha256 hashes, for CPython 3.11 on x86_64 Linux
# (manylinux_2_28), the platform this project is tested on. main.lock is resolved inside
# test.lock, so the two agree on every shared package.
# Run from the project root:  bash scripts/lock.sh   (needs the registry; takes seconds)
set -euo pipefail
cd "$(dirname "$0")/.."
command -v uv >/dev/null || python -m pip install -q "uv==0.13.8"
common=(--generate-hashes --python-version 3.11 --python-platform x86_64-manylinux_2_28
        --custom-compile-command "bash scripts/lock.sh")
uv pip compile pyproject.toml requirements/build.in --extra test -c requirements/torch-pins.txt \
    "${common[@]}" -o requirements/test.lock
uv pip compile pyproject.toml requirements/build.in -c requirements/test.lock \
    "${common[@]}" -o requirements/main.lock
