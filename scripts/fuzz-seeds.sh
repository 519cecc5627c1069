#!/usr/bin/env bash
# Regenerates the fuzz targets' committed seeds (fuzz/corpus/TARGET/) from
# the real things, after a change of a file format or of the protocol:
# - world, run_config: the shipped worlds/*.toml and configs/*.toml;
# - rpc_server, rpc_client: traffic between AirSimClient and `skyfollow
#   serve`, captured by an ignored test in crates/airsim;
# - policy, checkpoint: files saved by a tiny agent, written by the harnesses
#   themselves when FUZZ_WRITE_SEEDS is set.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
cp worlds/*.toml fuzz/corpus/world/
cp configs/*.toml fuzz/corpus/run_config/
cargo test -q -p skyfollow-airsim capture_fuzz_seeds -- --ignored
cd fuzz
export RUSTC_BOOTSTRAP=1
cargo fuzz build -s none policy
cargo fuzz build -s none checkpoint
bin="target/x86_64-unknown-linux-gnu/release"
input="$(mktemp)"
# Selector 1 (online.safetensors) makes the checkpoint harness load the rest.
printf '\001' >"$input"
FUZZ_WRITE_SEEDS=corpus/policy "$bin/policy" "$input"
FUZZ_WRITE_SEEDS=corpus/checkpoint "$bin/checkpoint" "$input"
rm -f "$input"
du -sh corpus
