#!/usr/bin/env bash
# Regenerates environment.lock from pyproject.toml (runtime + dev extras), every package
# pinned with hashes, for CPython 3.11 on x86-64 Linux (the project's machines).
set -euo pipefail
cd "$(dirname "$0")/.."
# uv prefers the versions already in its output file: start from the current lock, so that
# adding a dependency changes no other pin
tmp=$(mktemp)
grep -v '^#' environment.lock > "$tmp" 2> /dev/null || true
CMD="uv pip compile pyproject.toml --extra dev --generate-hashes --python-version 3.11 --python-platform x86_64-manylinux_2_28 --no-header"
$CMD -q -o "$tmp"
{
  echo "# environment.lock -- every package of the project's environment, pinned with hashes."
  echo "# Generated from pyproject.toml (dependencies + the 'dev' extra) by:"
  echo "#   $CMD"
  echo "# with uv $(uv --version | awk '{print $2}') (run ./scripts/lock.sh or 'make lock' to regenerate)."
  echo "# Target: CPython 3.11, x86-64 Linux. Install with:"
  echo "#   pip install --require-hashes -r environment.lock && pip install --no-deps -e ."
  cat "$tmp"
} > environment.lock.new
mv environment.lock.new environment.lock
rm -f "$tmp"
echo "wrote environment.lock ($(grep -c '==' environment.lock) packages)"
