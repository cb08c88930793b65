#!/usr/bin/env bash
# What CI does, timed: clone this repository's HEAD into a fresh directory and run .ci/run there
# (the README's test command from scratch: setup, cold build, every test). `cargo xtask report ci`
# runs it for docs/results.md.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
dir="$(mktemp -d /tmp/clutch-fmu-ci.XXXXXX)"
trap 'rm -rf "$dir"' EXIT
git clone -q "$root" "$dir/clone"
cd "$dir/clone"
echo "clean clone of $(git rev-parse --short=10 HEAD) in $dir/clone"
bash .ci/run
