#!/usr/bin/env bash
# Conformance of `skyfollow serve` with the official AirSim Python client.
#
# Creates the virtual environment if missing (airsim 1.8.1 and the pins its
# old msgpack-rpc-python needs), builds skyfollow, starts `skyfollow serve`
# on a free loopback port, runs conformance.py against it, stops the server.
# Exits non-zero if anything fails. AIRSIM_VENV overrides the venv location.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/../.." && pwd)"
venv="${AIRSIM_VENV:-$here/.venv}"
source "$root/tests/lib/venv.sh"

# msgpack-rpc-python 0.4.1 needs msgpack-python 0.5.x and tornado < 5;
# airsim's setup.py imports numpy and msgpackrpc, so they come first and
# the builds run without isolation. --no-deps keeps airsim from pulling
# opencv and numpy 2.
ensure_venv "$venv" "airsim msgpackrpc numpy" "airsim==1.8.1" \
    "numpy<2" "msgpack-python==0.5.6" "tornado==4.5.3" wheel \
    -- --no-deps --no-build-isolation "msgpack-rpc-python==0.4.1" \
    -- --no-deps --no-build-isolation "airsim==1.8.1"

cd "$root"
bin="$(skyfollow_debug_bin "$venv/bin/python")"

log="$(mktemp)"
"$bin" serve --world hallway --addr 127.0.0.1:0 --seed 1 >"$log" 2>&1 &
server=$!
cleanup() {
    kill "$server" 2>/dev/null || true
    wait "$server" 2>/dev/null || true
    rm -f "$log"
}
trap cleanup EXIT

addr=""
for _ in $(seq 1 200); do
    addr="$(sed -n 's/^listening on //p' "$log" | head -n 1)"
    [ -n "$addr" ] && break
    if ! kill -0 "$server" 2>/dev/null; then
        echo "skyfollow serve exited early:" >&2
        cat "$log" >&2
        exit 1
    fi
    sleep 0.05
done
if [ -z "$addr" ]; then
    echo "skyfollow serve did not start within 10 s:" >&2
    cat "$log" >&2
    exit 1
fi
echo "skyfollow serve on $addr" >&2

timeout 300 "$venv/bin/python" "$here/conformance.py" --port "${addr##*:}"
