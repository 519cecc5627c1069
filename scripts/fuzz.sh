#!/usr/bin/env bash
# Runs one cargo-fuzz target (fuzz/fuzz_targets/TARGET.rs) for SECONDS.
#
#   bash scripts/fuzz.sh TARGET SECONDS      e.g. bash scripts/fuzz.sh world 600
#   bash scripts/fuzz.sh --list              the targets
#
# Installs cargo-fuzz if it is missing. The toolchain is stable: cargo fuzz
# passes nightly-only -Z flags to rustc, which stable accepts with
# RUSTC_BOOTSTRAP=1. No sanitizer (`-s none`): the code is safe Rust except
# the agent's kernels, which the targets do not run on hostile sizes, and
# AddressSanitizer would halve the executions; debug assertions and
# overflow checks stay on (cargo fuzz's default), so an arithmetic overflow
# is a crash.
#
# Limits: an input taking over 1 s is a hang (-timeout=1; FUZZ_TIMEOUT=S
# changes it: on a loaded machine a fast input can wait over 1 s for a
# core), one allocation
# over 1 GiB or a process over 2 GiB is a crash. The committed seeds are
# fuzz/corpus/TARGET/ (read, never written; policy and checkpoint generate
# theirs, below); what the run finds goes to
# fuzz/work/TARGET/ and crashes to fuzz/artifacts/TARGET/ (both ignored by
# git). Exits non-zero on a crash, hang or limit hit, and prints the input's
# path: turn it into a regression test in the owning crate.
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root/fuzz"
targets="$(sed -n 's/^name = "\(.*\)"$/\1/p' Cargo.toml | grep -v '^skyfollow-fuzz$')"
if [[ "${1:-}" == "--list" ]]; then
    echo "$targets"
    exit 0
fi
target="${1:?usage: scripts/fuzz.sh TARGET SECONDS (targets: $(echo $targets))}"
seconds="${2:?usage: scripts/fuzz.sh TARGET SECONDS}"
if ! grep -qx "$target" <<<"$targets"; then
    echo "unknown target $target; expected one of: $(echo $targets)" >&2
    exit 2
fi

if ! cargo fuzz --version >/dev/null 2>&1; then
    cargo install --locked cargo-fuzz --version 0.13.2
fi
export RUSTC_BOOTSTRAP=1

work="$root/fuzz/work/$target"
mkdir -p "$work"
cargo fuzz build -s none "$target"
# FUZZ_KEEP_GOING=1 runs the whole time whatever it finds (libFuzzer's fork
# mode with one worker), collecting every crash in fuzz/artifacts/TARGET/;
# without it the run stops at the first.
keep_going=()
if [[ "${FUZZ_KEEP_GOING:-}" == 1 ]]; then
    keep_going=(-fork=1 -ignore_crashes=1 -ignore_timeouts=1 -ignore_ooms=1)
fi
# The committed seeds (text: worlds, configs, RPC traffic) are in
# corpus/TARGET; the targets that read weights (policy, checkpoint) write
# theirs from a tiny agent when FUZZ_WRITE_SEEDS is set, on the first input,
# so no weights are tracked: generate them into work/TARGET-seeds (ignored).
seeds=()
[[ -d "corpus/$target" ]] && seeds+=("corpus/$target")
if grep -q FUZZ_WRITE_SEEDS "fuzz_targets/$target.rs"; then
    generated="$root/fuzz/work/$target-seeds"
    mkdir -p "$generated"
    first="$(mktemp)"
    # Selector 1 (online.safetensors) makes the checkpoint harness load the rest.
    printf '\001' >"$first"
    log="$generated.log"
    if ! FUZZ_WRITE_SEEDS="$generated" \
        "target/$(rustc -vV | sed -n 's/^host: //p')/release/$target" "$first" >"$log" 2>&1; then
        echo "fuzz.sh: writing the $target seeds failed:" >&2
        cat "$log" >&2
        exit 1
    fi
    rm -f "$first"
    seeds+=("$generated")
fi
# The first corpus directory receives new inputs; the seeds come after it.
cargo fuzz run -s none "$target" "$work" "${seeds[@]}" -- \
    -max_total_time="$seconds" -timeout="${FUZZ_TIMEOUT:-1}" -rss_limit_mb=2048 -malloc_limit_mb=1024 \
    -print_final_stats=1 "${keep_going[@]}"
