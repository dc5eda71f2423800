#!/usr/bin/env bash
# A Rerun recording of an episode (`stovsg run --rerun`), read back with the rerun-sdk Python
# package (PyPI; the version the `rerun` crate is pinned to, installed into the local .venv): its
# entities and timelines are there and its counts match the episode's record.
set -euo pipefail
cd "$(dirname "$0")/.."
RERUN_VERSION=0.36.3
venv=.venv
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
if ! "$venv/bin/python" -c "import rerun, sys; sys.exit(rerun.__version__ != '$RERUN_VERSION')" 2>/dev/null; then
  "$venv/bin/pip" install -q "rerun-sdk==$RERUN_VERSION" \
    || { echo "rerun_check: cannot install rerun-sdk $RERUN_VERSION from PyPI into $venv" >&2; exit 1; }
fi
out=target/rerun-check
mkdir -p "$out"
cargo build --release -q
target/release/stovsg run assets/scenarios/occlusion_after_command.toml \
  --rerun "$out/episode.rrd" --json >"$out/episode.json"
"$venv/bin/python" - "$out/episode.rrd" "$out/episode.json" <<'PY'
import collections, json, sys
from rerun.experimental import RrdReader

rows = collections.Counter()
timelines = set()
texts = collections.defaultdict(list)
for chunk in RrdReader(sys.argv[1]).stream():
    e = chunk.entity_path
    rows[e] += chunk.num_rows
    timelines.update(chunk.timeline_names)
    if e in ("/verdict", "/events/operator", "/events/temporal"):
        batch = chunk.to_record_batch()
        for name in batch.schema.names:
            if name.endswith(":text"):
                for v in batch.column(name).to_pylist():
                    texts[e].extend(v if isinstance(v, list) else [v])
record = json.load(open(sys.argv[2]))
m = record["metrics"]
frames = m["graph"]["frames"]
problems = []
for t in ("sim_time", "frame"):
    if t not in timelines:
        problems.append(f"no timeline {t} (have {sorted(timelines)})")
for e in ("/world/camera/image", "/world/camera/depth", "/world/camera/segmentation",
          "/world/graph/nodes", "/world/arm"):
    if rows[e] != frames:
        problems.append(f"{e}: {rows[e]} rows, the episode processed {frames} frames")
for e in ("/world/plan/target", "/world/plan/destination", "/world/truth/target"):
    if rows[e] != 1:
        problems.append(f"{e}: {rows[e]} rows, expected 1")
if texts["/events/operator"] != ["command issued (τ_u)", "command arrived"]:
    problems.append(f"/events/operator: {texts['/events/operator']}")
if len(texts["/verdict"]) != 1 or not texts["/verdict"][0].startswith(m["outcome"]):
    problems.append(f"/verdict: {texts['/verdict']} for outcome {m['outcome']}")
if not texts["/events/temporal"]:
    problems.append("no temporal events")
print(f"{sys.argv[1]}: {frames} frames; entities {dict(sorted(rows.items()))}")
if problems:
    print("\n".join(problems))
    sys.exit(1)
print("the recording has every entity and timeline, with the episode's counts")
PY
