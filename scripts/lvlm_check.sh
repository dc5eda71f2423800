#!/usr/bin/env bash
# The LVLM planner's whole HTTP path in CI, without a GPU: `stovsg serve-planner` answers
# OpenAI-compatible chat completions on loopback with the deterministic `subgraph` planner; the
# `smoke` suite runs with `--planner subgraph` in process and with `--planner lvlm` through the
# server, and every episode must come out the same (outcome, actions, grounding). Then the paper's
# zero-latency ablation, plan similarity with (`lvlm`) and without (`lvlm-raw`) ST-OVSG, against
# the same server (a stand-in: without a scene graph it restates the instruction's objects).
# Point STOVSG_LVLM_URL at a real server (vLLM, Ollama) to run the ablation with a model.
set -euo pipefail
cd "$(dirname "$0")/.."
bin=target/release/stovsg
cargo build --release -q
log=$(mktemp)
"$bin" serve-planner --port 0 >"$log" 2>&1 &
server=$!
trap 'kill $server 2>/dev/null || true' EXIT
for _ in $(seq 100); do
    grep -q "listening on" "$log" && break
    sleep 0.1
done
url=$(sed -n 's/^listening on //p' "$log")
[ -n "$url" ] || { echo "serve-planner did not start:"; cat "$log"; exit 1; }
echo "serve-planner at $url"
out=target/sweep-lvlm
"$bin" sweep --suite smoke --planners subgraph,lvlm --lvlm-url "$url" --out "$out"
python3 - "$out/episodes.jsonl" <<'PY'
import json, sys
by = {}
for line in open(sys.argv[1]):
    r = json.loads(line)
    c, m = r["config"], r["metrics"]
    key = (c["scenario"], c["latency"], c["seed"])
    plan = m.get("plan") or {}
    by.setdefault(key, {})[c["planner"]] = (
        m["outcome"], m["success"], plan.get("actions"), m["grounding"], m["abstained"],
    )
pairs = [v for v in by.values() if {"subgraph", "lvlm"} <= set(v)]
bad = [(k, v) for k, v in by.items() if v.get("subgraph") != v.get("lvlm")]
families = {k[0].split("-")[0] for k in by}
print(f"{len(pairs)} episode pairs over {len(families)} families ({', '.join(sorted(families))})")
for k, v in bad:
    print("differs:", k, v.get("subgraph"), "vs", v.get("lvlm"))
if len(pairs) < 20 or bad:
    sys.exit(1)
print("the LVLM path through serve-planner reproduces the subgraph planner episode for episode")
PY
# The zero-latency ablation: one command, a summary table (plan similarity per family).
"$bin" sweep --suite smoke --planners lvlm,lvlm-raw --latencies 0 --lvlm-url "${STOVSG_LVLM_URL:-$url}" --out target/ablation
python3 - target/ablation/summary.md <<'PY'
import sys
text = open(sys.argv[1]).read()
start = text.index("Plan similarity to the operator")
print(text[start:text.index("\n\n", text.index("|", start))])
PY
