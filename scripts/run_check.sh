#!/usr/bin/env bash
# The main job as a user runs it: `scripts/run.sh` writes out/report/ with every file the README
# names, and prints its headline.
set -euo pipefail
cd "$(dirname "$0")/.."
mkdir -p target
scripts/run.sh >target/run.log 2>&1 || { tail -30 target/run.log; exit 1; }
fail=0
for f in summary.md summary.json episodes.jsonl timing.json sweep.json; do
  [ -s "out/report/$f" ] || { echo "run_check: out/report/$f is missing or empty" >&2; fail=1; }
done
for fam in occlusion moved_target moved_reference distractor control; do
  for ext in svg png; do
    [ -s "out/report/plots/$fam.$ext" ] || { echo "run_check: out/report/plots/$fam.$ext is missing" >&2; fail=1; }
  done
done
for what in failed succeeded; do
  compgen -G "out/report/recordings/$what-*.rrd" >/dev/null \
    || { echo "run_check: no $what episode's recording in out/report/recordings" >&2; fail=1; }
done
grep -q "^headline, suite \`smoke\`" target/run.log || { echo "run_check: no headline printed" >&2; fail=1; }
[ $fail = 0 ] || exit 1
grep "^headline" target/run.log
echo "run_check: out/report has the summary, the plots as SVG and PNG, two recordings and the headline"
