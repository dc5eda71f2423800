#!/usr/bin/env bash
# The official UFACTORY Python SDK against `stovsg emulator` (run by scripts/test.sh): installs
# xarm-python-sdk 1.18.4 from PyPI into the local venv .venv, starts the emulator on loopback
# (command port 15502, the SDK's standard report port 30002) in front of the tabletop scene, runs
# scripts/xarm_sdk_check.py, and stops the emulator. Then the 30 s soak: the driver and the SDK
# take turns to connect, move and disconnect against one emulator, and memory, threads and file
# descriptors must stay flat (`stovsg bench soak --assert`; the 5-minute figure is in BENCHMARKS).
set -euo pipefail
cd "$(dirname "$0")/.."
venv=.venv
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/python" -c "import xarm" 2>/dev/null \
  || "$venv/bin/pip" install -q xarm-python-sdk==1.18.4 \
  || { echo "xarm_sdk_check: cannot install xarm-python-sdk from PyPI (offline?)" >&2; exit 1; }
port=${XARM_CHECK_PORT:-15502}
cargo build --release -q
./target/release/stovsg emulator --port "$port" --report-port 30002 --time-scale 2 --duration 300 \
  > target/xarm-emulator.log 2>&1 &
emu=$!
trap 'kill $emu 2>/dev/null || true' EXIT
for _ in $(seq 50); do
  grep -q "xArm emulator" target/xarm-emulator.log 2>/dev/null && break
  kill -0 $emu 2>/dev/null || { cat target/xarm-emulator.log >&2; exit 1; }
  sleep 0.1
done
timeout 240 "$venv/bin/python" scripts/xarm_sdk_check.py 127.0.0.1 "$port"
kill $emu 2>/dev/null || true
wait $emu 2>/dev/null || true
./target/release/stovsg bench soak --seconds "${XARM_SOAK_SECONDS:-30}" --python "$venv/bin/python" --assert
