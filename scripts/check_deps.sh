#!/usr/bin/env bash
# The crate graph's promises (README, "Architecture"), checked with `cargo tree`: the shared core,
# the robot driver, the simulator and the planner stay free of what they must not compile, the
# scenario crates keep their arrows one way, and the driver builds on its own.
#
#   scripts/check_deps.sh              check this checkout
#   scripts/check_deps.sh --self-test  check that the check fails: a copy of the workspace with a
#                                      forbidden edge added (clap into stovsg-scenario) must fail
#                                      and name the edge
#
# CHECK_DEPS_NO_BUILD=1 leaves out the last step (building stovsg-robot alone).
set -euo pipefail
cd "$(dirname "$0")/.."

if [[ "${1:-}" == "--self-test" ]]; then
    tmp=$(mktemp -d)
    trap 'rm -rf "$tmp"' EXIT
    git ls-files -z | xargs -0 -I{} cp --parents {} "$tmp"
    cp scripts/check_deps.sh "$tmp/scripts/check_deps.sh"
    # A forbidden edge: the scenario file crate taking the CLI library.
    sed -i 's/^\[dependencies\]$/[dependencies]\nclap.workspace = true/' "$tmp/scenarios/scenario/Cargo.toml"
    if out=$(cd "$tmp" && CARGO_NET_OFFLINE=true CHECK_DEPS_NO_BUILD=1 scripts/check_deps.sh 2>&1); then
        echo "$out" >&2
        echo "self-test: the check passed with clap in stovsg-scenario" >&2
        exit 1
    fi
    if ! grep -q "error: stovsg-scenario .*depends on clap" <<<"$out"; then
        echo "$out" >&2
        echo "self-test: the check failed without naming the forbidden edge" >&2
        exit 1
    fi
    echo "ok: the check fails on a forbidden edge (clap in stovsg-scenario)"
    exit 0
fi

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
    deps=$(cargo tree -p "$crate" "${flags[@]}" -e normal --prefix none | awk '{print $1}' | sort -u)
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

# The scenario crates (README, "Architecture"): arrows one way, the CLI library only in the
# binary, the data formats' libraries only in stovsg-formats.
SCENARIO_CRATES=(stovsg-latency stovsg-scenario stovsg-formats stovsg-episode stovsg-sweep stovsg-bench)
FORMATS_LIBS=(rerun mcap re_cdr zstd lz4 resvg)
check stovsg-latency "${HEAVY[@]}" clap stovsg-core stovsg-sim stovsg-perception stovsg-robot \
    stovsg-planner "${SCENARIO_CRATES[@]:1}" "${FORMATS_LIBS[@]}"
check stovsg-scenario clap stovsg-robot stovsg-robot-sim "${SCENARIO_CRATES[@]:2}" "${FORMATS_LIBS[@]}"
check stovsg-formats clap stovsg-latency stovsg-scenario stovsg-episode stovsg-sweep stovsg-bench
check stovsg-episode clap stovsg-sweep stovsg-bench
check stovsg-sweep clap stovsg-bench
check stovsg-bench clap stovsg-sweep
# Direct dependencies: only stovsg-formats names the formats' libraries.
for crate in stovsg-latency stovsg-scenario stovsg-episode stovsg-sweep stovsg-bench stovsg-scenarios; do
    check "$crate" --depth 1 -- "${FORMATS_LIBS[@]}"
done
[[ $fail == 0 ]] || exit 1
[[ -n "${CHECK_DEPS_NO_BUILD:-}" ]] && exit 0
# The driver on the robot's PC: the xArm codec, driver, kinematics, limits, traits and the skill
# executor, built alone.
cargo build --release -q -p stovsg-robot --lib
echo "ok: stovsg-robot builds alone"
