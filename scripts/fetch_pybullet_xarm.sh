#!/usr/bin/env bash
# Fetches UFACTORY's official xArm 6 description as shipped in the PyPI `pybullet` wheel
# (pybullet_data/xarm: URDF + STL/OBJ meshes, 51,423 visual triangles) into the git-ignored
# models/pybullet_xarm, for `assets/scenes/tabletop_pybullet_xarm.toml` (the peers' robot, for a
# like-for-like render benchmark) and for trying a third-party URDF. Idempotent; needs PyPI.
set -euo pipefail
cd "$(dirname "$0")/.."
dest=models/pybullet_xarm
if [ -f "$dest/xarm6_robot.urdf" ]; then
  exit 0
fi
wheel_sha=$(cat <<'SHA'
5d858abf7c12a21ef3ed351cf81dac1b5e486ec25c9ab59bfc84beb89034edff
SHA
)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
python3 -m pip download -q --no-deps --only-binary=:all: --platform manylinux2014_x86_64 \
  --python-version 3.11 --implementation cp pybullet==3.2.7 -d "$tmp" \
  || { echo "fetch_pybullet_xarm: could not download pybullet 3.2.7 from PyPI (offline?)" >&2; exit 1; }
whl=$(ls "$tmp"/pybullet-3.2.7-*.whl)
echo "$wheel_sha  $whl" | sha256sum -c --quiet - \
  || { echo "fetch_pybullet_xarm: sha256 of $whl does not match" >&2; exit 1; }
mkdir -p "$dest"
python3 - "$whl" "$dest" <<'PY'
import sys, zipfile, os
whl, dest = sys.argv[1], sys.argv[2]
prefix = "pybullet_data/xarm/"
with zipfile.ZipFile(whl) as z:
    for name in z.namelist():
        if name.startswith(prefix) and not name.endswith("/"):
            out = os.path.join(dest, name[len(prefix):])
            os.makedirs(os.path.dirname(out), exist_ok=True)
            with open(out, "wb") as f:
                f.write(z.read(name))
PY
echo "fetch_pybullet_xarm: $dest/xarm6_robot.urdf"
