#!/usr/bin/env bash
# ROS 2 bags both ways against the `rosbags` Python package (PyPI, pinned, in the local .venv):
#  1. a bag rosbags writes from a rendered folder (realsense-ros topics, bgr8 colour, 16UC1 depth)
#     gives, through `stovsg graph eval --bag`, the same graph accuracies as the folder itself;
#  2. a bag `stovsg render --bag` writes is read by rosbags with every message decoded and equal
#     to the folder rendered with it.
set -euo pipefail
cd "$(dirname "$0")/.."
ROSBAGS_VERSION=0.11.9
venv=.venv
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
if ! "$venv/bin/python" -c "import importlib.metadata as m, sys; sys.exit(m.version('rosbags') != '$ROSBAGS_VERSION')" 2>/dev/null; then
  "$venv/bin/pip" install -q "rosbags==$ROSBAGS_VERSION" numpy pillow \
    || { echo "bag_check: cannot install rosbags $ROSBAGS_VERSION from PyPI into $venv" >&2; exit 1; }
fi
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$(mktemp -d)}"
out=target/bag-check
rm -rf "$out" && mkdir -p "$out"
cargo build --release -q
stovsg=target/release/stovsg
$stovsg render --frames 30 --out "$out/rec" --bag "$out/stovsg.mcap"
"$venv/bin/python" scripts/bag_check.py read "$out/rec" "$out/stovsg.mcap"
"$venv/bin/python" scripts/bag_check.py write "$out/rec" "$out/rosbags"
$stovsg graph eval --frames "$out/rec" --json >"$out/folder.json"
$stovsg graph eval --bag "$out/rosbags" --json >"$out/bag.json"
"$venv/bin/python" - "$out/folder.json" "$out/bag.json" <<'PY'
import json, sys
a, b = (json.load(open(p)) for p in sys.argv[1:])
keys = ("node_accuracy", "object_recall", "spatial_accuracy", "temporal_accuracy",
        "id_switches", "fragmentations", "frames", "bad_frames")
diff = [k for k in keys if a.get(k) != b.get(k)]
if diff:
    for k in diff:
        print(f"{k}: folder {a.get(k)} vs bag {b.get(k)}")
    sys.exit(1)
acc = lambda x: f"{x['value']:.3f} ({x['correct']}/{x['total']})"
print(f"graph eval, folder and rosbags-written bag alike: node {acc(a['node_accuracy'])}, "
      f"spatial {acc(a['spatial_accuracy'])}, temporal {acc(a['temporal_accuracy'])}, "
      f"{a['id_switches']} ID switches over {a['frames']} frames")
PY
