#!/usr/bin/env bash
# The crate graph's promises (README, "Architecture"), checked with `cargo tree`: the shared core,
# the robot driver, the simulator and the planner stay free of what they must not compile, and the
# driver builds on its own.
set -euo pipefail
cd "$(dirname "$0")/.."
fail=0
# check CRATE [cargo-tree flags --] FORBIDDEN...
check() {
    local crate=$1
    shift
    local flags=()
    if [[ "${1:-}" == --* && "$1" != "--" ]]; then
        while [[ "$1" != "--" ]]; do flags+=("$1"); shift; done
        shift
    fi
    local deps
    deps=$(cargo tree -p "$crate" "${flags[@]}" -e normal --prefix none --no-dedupe | awk '{print $1}' | sort -u)
    for bad in "$@"; do
        if grep -qx "$bad" <<<"$deps"; then
            echo "error: $crate ${flags[*]} depends on $bad" >&2
            cargo tree -p "$crate" "${flags[@]}" -e normal -i "$bad" >&2 || true
            fail=1
        fi
    done
    echo "ok: $crate ${flags[*]} has none of: $*"
}
HEAVY=(rapier3d wgpu ort tokenizers onig_sys)
check stovsg-core "${HEAVY[@]}" k stovsg-sim stovsg-perception stovsg-robot stovsg-planner
check stovsg-robot "${HEAVY[@]}" stovsg-sim stovsg-perception stovsg-planner
check stovsg-sim ort tokenizers onig_sys stovsg-perception stovsg-robot stovsg-planner
check stovsg-perception rapier3d wgpu stovsg-sim stovsg-robot stovsg-planner
check stovsg-perception --no-default-features -- ort tokenizers onig_sys
check stovsg-planner "${HEAVY[@]}" stovsg-sim stovsg-robot
check stovsg-robot-sim ort tokenizers onig_sys stovsg-perception stovsg-planner
[[ $fail == 0 ]] || exit 1
# The driver on the robot's PC: the xArm codec, driver, kinematics, limits, traits and the skill
# executor, built alone.
cargo build --release -q -p stovsg-robot --lib
echo "ok: stovsg-robot builds alone"
