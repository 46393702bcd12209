#!/usr/bin/env bash
# Install hand's six binaries and the deployment kit from a built workspace: a thin wrapper of
# `hand install` (which holds the kit and does the work).
#   deploy/install.sh [--prefix /usr/local] [--root DIR]
# Build first: cargo build --release --workspace
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
if [ ! -x "$root/target/release/hand" ]; then
  echo "target/release/hand is missing: run cargo build --release --workspace first" >&2
  exit 2
fi
exec "$root/target/release/hand" install "$@"
