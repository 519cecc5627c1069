#!/usr/bin/env bash
# `fly` over MAVLink against `eval` in process: the same policy, world and
# seeds, flown through `skyfollow serve --mavlink` (the emulated PX4, the
# served camera) in lock-step. Prints both follow rates and fails when they
# differ by more than 0.05 (the goal of docs/flying.md).
#
# Usage: fly_vs_eval.sh [EPISODES] [WORLD] [POLICY] [SEED]
#   defaults: 20 simple models/simple.safetensors 1000; SKYFOLLOW=binary
#   (unset: builds the dev-profile binary, as tests/mavlink/run.sh does);
#   FLY_SET="key=value ..." sets `[fly]` keys for fly only (e.g. the
#   lost-person failsafe off: fly.lost_hold_after_s=1e6 fly.lost_timeout_s=1e6).
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/../.." && pwd)"
episodes="${1:-20}"
world="${2:-simple}"
policy="${3:-models/simple.safetensors}"
seed="${4:-1000}"
cd "$root"
bin="${SKYFOLLOW:-}"
if [ -z "$bin" ]; then
    source "$root/tests/lib/venv.sh"
    bin="$(skyfollow_debug_bin)"
fi

# The served camera renders at the policy's observation size, as eval does.
size="$(python3 -c '
import json, struct, sys
p = sys.argv[1]
if not p.endswith(".safetensors"):
    print("84 84"); sys.exit()
f = open(p, "rb"); n = struct.unpack("<Q", f.read(8))[0]
m = json.loads(f.read(n))["__metadata__"]; print(m["width"], m["height"])' "$policy")"
read -r width height <<<"$size"

port="$(python3 -c 'import socket; s=socket.socket(socket.AF_INET, socket.SOCK_DGRAM); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')"
log="$(mktemp)"
"$bin" serve --world "$world" --addr 127.0.0.1:0 --paused --width "$width" --height "$height" \
    --mavlink "udpout:127.0.0.1:$port" >"$log" 2>"$log.err" &
server=$!
cleanup() { kill "$server" 2>/dev/null || true; wait "$server" 2>/dev/null || true; rm -f "$log" "$log.err" "$log.fly"; }
trap cleanup EXIT
addr=""
for _ in $(seq 1 200); do
    addr="$(sed -n 's/^listening on //p' "$log" | head -n 1)"
    [ -n "$addr" ] && break
    sleep 0.05
done
[ -n "$addr" ] || { echo "serve did not start" >&2; cat "$log.err" >&2; exit 1; }

start=$(date +%s)
eval_json="$("$bin" eval --policy "$policy" --world "$world" --episodes "$episodes" --seed "$seed" --json)"
mid=$(date +%s)
fly_json="$("$bin" fly --mavlink "udpin:127.0.0.1:$port" --arm --lockstep --policy "$policy" \
    --world "$world" --backend airsim --airsim-addr "$addr" --episodes "$episodes" --seed "$seed" \
    $(for kv in ${FLY_SET:-}; do printf -- '--set %s ' "$kv"; done) --json 2>"$log.fly")" || echo "fly reported failsafes (see below)" >&2
end=$(date +%s)
grep -E "FAILSAFE|error" "$log.fly" >&2 || true
python3 - "$eval_json" "$fly_json" "$((mid - start))" "$((end - mid))" <<'PY'
import json, sys
e, f = json.loads(sys.argv[1]), json.loads(sys.argv[2])
ends = {}
for fl in f["flights"]:
    ends[fl["end"]] = ends.get(fl["end"], 0) + 1
d = f["follow_rate"] - e["follow_rate"]
print("eval follow_rate %.3f (collisions %.2f) in %s s" % (e["follow_rate"], e["collision_rate"], sys.argv[3]))
print("fly  follow_rate %.3f (collisions %.2f) in %s s, flights %s" % (f["follow_rate"], f["collision_rate"], sys.argv[4], ends))
print("difference %+.3f over %d episodes" % (d, f["episodes"]))
sys.exit(0 if abs(d) <= 0.05 else 1)
PY
