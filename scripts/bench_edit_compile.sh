#!/usr/bin/env bash
# The edit-compile loop (BENCHMARKS, "The house"): `touch` one file, then `cargo build --release`
# (the `stovsg` binary), timed, for a file of the judge and a file of the bag reader, alternating
# between this checkout and an older one, each with its own target folder (two checkouts of one
# workspace must not share one: Cargo names a member's artifacts by its path inside the
# workspace, so the two would overwrite each other's and every build would rebuild them all).
#
#   scripts/bench_edit_compile.sh OLD_CHECKOUT ROUNDS
#
# OLD_CHECKOUT is a worktree of a commit before the split (its judge is
# scenarios/src/episode/judge.rs, its bag reader scenarios/src/bag/read.rs). Both checkouts must
# have been built once (`cargo build --release`; copying this checkout's `target/` there first
# saves building the dependencies twice) so that only the touched crate and what depends on it
# are rebuilt. Prints one line per build: checkout, file, seconds.
set -euo pipefail
cd "$(dirname "$0")/.."
new=$(pwd)
old=${1:?usage: scripts/bench_edit_compile.sh OLD_CHECKOUT ROUNDS}
rounds=${2:-2}
unset CARGO_TARGET_DIR
time_build() { # DIR FILE
    touch "$1/$2"
    local t0 t1
    t0=$(date +%s.%N)
    (cd "$1" && cargo build --release -q)
    t1=$(date +%s.%N)
    printf '%s\t%s\t%.1f\n' "$(git -C "$1" rev-parse --short HEAD)" "$2" "$(echo "$t1 - $t0" | bc)"
}
# Warm both: nothing left to build but the touched crate.
(cd "$old" && cargo build --release -q)
cargo build --release -q
for _ in $(seq "$rounds"); do
    time_build "$old" scenarios/src/episode/judge.rs
    time_build "$new" scenarios/episode/src/judge.rs
    time_build "$old" scenarios/src/bag/read.rs
    time_build "$new" scenarios/formats/src/bag/read.rs
done
