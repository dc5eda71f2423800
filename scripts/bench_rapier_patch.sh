#!/usr/bin/env bash
# Measures a patch to Rapier against the Rapier the workspace builds with, side by side:
# `stovsg bench physics` alternating between the two builds, and the standard episode's recording
# from each (`run --record`, compared file for file). The patch is not part of stovsg's build; this
# is how a Rapier change proposed upstream is measured here (BENCHMARKS.md, issue 19).
#
#   scripts/bench_rapier_patch.sh [PATCH] [ROUNDS]
#
# PATCH defaults to sim/patches/rapier3d-0.36.1-sparse-mass-matrix.patch (paths relative to the
# rapier3d crate's root), ROUNDS to 3. The patched build goes to target/rapier-patched (a full
# release build the first time); Cargo.lock is put back as it was afterwards.
set -euo pipefail
cd "$(dirname "$0")/.."
patch_file="$(realpath "${1:-sim/patches/rapier3d-0.36.1-sparse-mass-matrix.patch}")"
rounds="${2:-3}"
[ -f "$patch_file" ] || { echo "bench_rapier_patch: no patch file \`$patch_file\`" >&2; exit 2; }
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$(mktemp -d)}"

# The rapier3d source the workspace resolves to (the registry's copy), patched in target/.
manifest="$(cargo metadata --format-version 1 --locked | python3 -c '
import json, sys
m = json.load(sys.stdin)
print(next(p["manifest_path"] for p in m["packages"] if p["name"] == "rapier3d"))')"
src="target/rapier3d-patched"
rm -rf "$src"
mkdir -p target
cp -r "$(dirname "$manifest")" "$src"
patch -d "$src" -p1 --quiet < "$patch_file"

cargo build --release -q
cp Cargo.lock target/Cargo.lock.before-rapier-patch
trap 'cp target/Cargo.lock.before-rapier-patch Cargo.lock' EXIT
CARGO_TARGET_DIR=target/rapier-patched cargo build --release -q \
  --config "patch.crates-io.rapier3d.path=\"$(realpath "$src")\""

base=target/release/stovsg
patched=target/rapier-patched/release/stovsg
echo "== bench physics --steps 20000, alternating ($rounds rounds)"
for _ in $(seq "$rounds"); do
  echo "rapier as built:"; "$base" bench physics --steps 20000 | tail -n +2
  echo "rapier patched:"; "$patched" bench physics --steps 20000 | tail -n +2
done
echo "== the standard episode's recording, both builds"
rec="$(mktemp -d)"
"$base" run assets/scenarios/occlusion_after_command.toml --record "$rec/base" > /dev/null
"$patched" run assets/scenarios/occlusion_after_command.toml --record "$rec/patched" > /dev/null
if diff -rq "$rec/base" "$rec/patched" > /dev/null; then
  echo "recordings identical ($(ls "$rec/base" | wc -l) files)"
else
  echo "recordings differ:"
  diff -rq "$rec/base" "$rec/patched" | head -20
fi
rm -rf "$rec"
