#!/usr/bin/env bash
# A real two-node Ray cluster on one machine, for testing scale-out without
# a second machine: two network namespaces joined by a veth pair, the Ray
# head in one (10.77.0.1), a Ray worker node in the other (10.77.0.2). Every
# address Ray binds is inside those namespaces (nothing listens on the
# machine's own interfaces), and each node gets its own temp dir and CPUs.
# Needs root (ip netns, ip link) and a venv with ray (RAY_VENV).
#
#   sudo scripts/ray-two-nodes.sh up        # namespaces, veth, head, worker; idempotent
#   sudo scripts/ray-two-nodes.sh status    # the nodes Ray sees
#   sudo scripts/ray-two-nodes.sh run CMD   # CMD in the head's namespace, RAY_ADDRESS set
#   sudo scripts/ray-two-nodes.sh down      # stop both nodes, delete the namespaces; idempotent
#
# for example
#   sudo scripts/ray-two-nodes.sh run "$RAY_VENV/bin/python" examples/rllib_dqn.py --address 10.77.0.1:6379
#
# Env: RAY_VENV (default .venv-ray; its bin/ray and bin/python are used),
# CPUS_PER_NODE (Ray's CPU count per node, default 1: the two nodes share
# this machine's cores), OBJECT_STORE_MB (per node, default 512), NS_HEAD /
# NS_WORKER (namespace names, default sfray-head / sfray-worker), HEAD_IP /
# WORKER_IP (default 10.77.0.1 / 10.77.0.2, a /24), RAY_PORT (default 6379).
#
# Ray 2.61 refuses to start without an auth token: `up` generates one in
# ~/.ray/auth_token if there is none (`ray get-auth-token --generate`); both
# nodes read the same file. On real machines, copy that token to each node.
#
# `down` ends exactly the processes running inside the two namespaces (by
# pid, from `ip netns pids`), never other Ray processes on the machine,
# which is why it does not call `ray stop` (that kills Ray by process name).
set -euo pipefail
cd "$(dirname "$0")/.."

venv="${RAY_VENV:-.venv-ray}"
ray="$venv/bin/ray"
ns_head="${NS_HEAD:-sfray-head}"
ns_worker="${NS_WORKER:-sfray-worker}"
head_ip="${HEAD_IP:-10.77.0.1}"
worker_ip="${WORKER_IP:-10.77.0.2}"
port="${RAY_PORT:-6379}"
cpus="${CPUS_PER_NODE:-1}"
store=$(( ${OBJECT_STORE_MB:-512} * 1024 * 1024 ))
veth_head="${ns_head:0:10}-v"
veth_worker="${ns_worker:0:10}-v"
export RAY_USAGE_STATS_ENABLED=0

need_root() {
    if [ "$(id -u)" != 0 ]; then
        echo "$0: needs root (network namespaces and veth links)" >&2
        exit 1
    fi
}

in_ns() { local ns=$1; shift; ip netns exec "$ns" "$@"; }

has_ns() { ip netns list | awk '{print $1}' | grep -qx "$1"; }

# Does this namespace run a raylet (a Ray node)?
raylet_in() {
    local pids
    pids=$(ip netns pids "$1" 2>/dev/null | tr '\n' ',')
    [ -n "$pids" ] && ps -o comm= -p "${pids%,}" | grep -qx raylet
}

network_up() {
    for ns in "$ns_head" "$ns_worker"; do
        has_ns "$ns" || ip netns add "$ns"
        in_ns "$ns" ip link set lo up
    done
    if ! in_ns "$ns_head" ip link show "$veth_head" >/dev/null 2>&1; then
        # A half-made pair (an earlier `up` stopped midway) is removed first.
        ip link del "$veth_head" 2>/dev/null || true
        in_ns "$ns_worker" ip link del "$veth_worker" 2>/dev/null || true
        ip link add "$veth_head" type veth peer name "$veth_worker"
        ip link set "$veth_head" netns "$ns_head"
        ip link set "$veth_worker" netns "$ns_worker"
    fi
    in_ns "$ns_head" ip addr replace "$head_ip/24" dev "$veth_head"
    in_ns "$ns_worker" ip addr replace "$worker_ip/24" dev "$veth_worker"
    in_ns "$ns_head" ip link set "$veth_head" up
    in_ns "$ns_worker" ip link set "$veth_worker" up
    # A default route through the veth, so that the usual "which source
    # address reaches the internet" probe (Ray's node-IP detection in drivers
    # and workers) answers this namespace's address. It leads nowhere: the
    # other end is the other namespace, which forwards nothing.
    in_ns "$ns_head" ip route replace default dev "$veth_head"
    in_ns "$ns_worker" ip route replace default dev "$veth_worker"
}

start_node() { # NS IP TEMP_DIR [ray start args...]
    local ns=$1 ip=$2 tmp=$3; shift 3
    if raylet_in "$ns"; then
        echo "$ns: Ray node $ip already up"
        return
    fi
    in_ns "$ns" "$ray" start --node-ip-address="$ip" --num-cpus="$cpus" \
        --object-store-memory="$store" --temp-dir="$tmp" --disable-usage-stats "$@"
}

cmd_up() {
    need_root
    [ -x "$ray" ] || { echo "$0: no $ray (set RAY_VENV to a venv with ray)" >&2; exit 1; }
    network_up
    "$ray" get-auth-token --generate >/dev/null
    start_node "$ns_head" "$head_ip" /tmp/sfray-head --head --port="$port" --include-dashboard=false
    start_node "$ns_worker" "$worker_ip" /tmp/sfray-worker --address="$head_ip:$port"
    WAIT_FOR="$head_ip $worker_ip" cmd_status
}

# The alive nodes, from a driver in the head's namespace; with WAIT_FOR
# (addresses), first waits up to 120 s for those nodes to be alive.
cmd_status() {
    in_ns "$ns_head" "$venv/bin/python" - "$head_ip:$port" "${WAIT_FOR:-}" <<'PY'
import sys, time
import ray
ray.init(address=sys.argv[1], logging_level="error", log_to_driver=False)
want, deadline = set(sys.argv[2].split()), time.time() + 120
alive = lambda: [n for n in ray.nodes() if n["Alive"]]
while want - {n["NodeManagerAddress"] for n in alive()}:
    if time.time() > deadline:
        sys.exit(f"nodes not up after 120 s: {sorted(want - {n['NodeManagerAddress'] for n in alive()})}")
    time.sleep(1)
for n in sorted(alive(), key=lambda n: n["NodeManagerAddress"]):
    print(n["NodeManagerAddress"], n["NodeID"][:12], "CPU", n["Resources"].get("CPU"),
          "head" if "node:__internal_head__" in n["Resources"] else "worker")
PY
}

stop_ns_processes() { # NS: TERM, then KILL after 15 s, every pid inside it
    local ns=$1 pids
    has_ns "$ns" || return 0
    pids=$(ip netns pids "$ns" | tr '\n' ' ')
    [ -n "$pids" ] || return 0
    echo "$ns: stopping pids $pids"
    # shellcheck disable=SC2086
    kill -TERM $pids 2>/dev/null || true
    for _ in $(seq 15); do
        [ -n "$(ip netns pids "$ns")" ] || return 0
        sleep 1
    done
    pids=$(ip netns pids "$ns" | tr '\n' ' ')
    # shellcheck disable=SC2086
    [ -z "$pids" ] || kill -KILL $pids 2>/dev/null || true
    sleep 1
}

cmd_down() {
    need_root
    stop_ns_processes "$ns_worker"
    stop_ns_processes "$ns_head"
    for ns in "$ns_worker" "$ns_head"; do
        # Deleting a namespace deletes its end of the veth pair, and so the pair.
        if has_ns "$ns"; then ip netns del "$ns"; fi
    done
    echo "down (logs stay in /tmp/sfray-head and /tmp/sfray-worker)"
}

cmd_run() {
    need_root
    has_ns "$ns_head" || { echo "$0: no namespace $ns_head: run '$0 up' first" >&2; exit 1; }
    RAY_ADDRESS="$head_ip:$port" in_ns "$ns_head" "$@"
}

case "${1:-}" in
    up) cmd_up ;;
    down) cmd_down ;;
    status) cmd_status ;;
    run) shift; cmd_run "$@" ;;
    *) echo "usage: $0 up | status | run CMD... | down" >&2; exit 2 ;;
esac
