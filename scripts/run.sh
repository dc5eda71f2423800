#!/usr/bin/env bash
# The main job (README): set-up, then render the standard tabletop scene to out/tabletop
# (colour, z16 depth, instance ids, camera.json) and print the renderer benchmark.
# Extra arguments go to `stovsg render`, e.g. scripts/run.sh --frames 90 --noise off.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
# Vulkan lavapipe asks libwayland for a session directory; give it an empty private one when the
# machine has no desktop session, which silences "XDG_RUNTIME_DIR is invalid" (nothing else changes).
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$(mktemp -d)}"
cargo run --release -- render --scene assets/scenes/tabletop.toml --out out/tabletop "$@"
cargo run --release -- bench render --frames 200
