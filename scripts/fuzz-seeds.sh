#!/usr/bin/env bash
# Regenerates the fuzz targets' committed seeds (fuzz/corpus/TARGET/) from
# the real things, after a change of a file format or of the protocol:
# - world, run_config: the shipped worlds/*.toml and configs/*.toml;
# - rpc_server, rpc_client: traffic between AirSimClient and `skyfollow
#   serve`, captured by an ignored test in crates/airsim;
# (policy and checkpoint have no committed seeds: their harnesses write them
# from a tiny agent when FUZZ_WRITE_SEEDS is set, which scripts/fuzz.sh does
# before each run, so no weights are tracked.)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
cp worlds/*.toml fuzz/corpus/world/
cp configs/*.toml fuzz/corpus/run_config/
cargo test -q -p skyfollow-airsim capture_fuzz_seeds -- --ignored
du -sh fuzz/corpus
