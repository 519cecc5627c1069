#!/usr/bin/env bash
# Independent MAVLink implementations judge skyfollow's (docs/flying.md):
# pymavlink parses everything `serve --mavlink` and `fly` send and drives the
# emulated vehicle (pymavlink_check.py); MAVSDK (the native C++ library of
# the `mavsdk` 4.x wheel) arms, takes off, flies offboard and reads the
# telemetry (mavsdk_check.py).
#
# Creates the virtual environment if missing (MAVLINK_VENV overrides where),
# builds skyfollow, runs both. Exits non-zero if any check fails.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/../.." && pwd)"
venv="${MAVLINK_VENV:-$here/.venv}"
source "$root/tests/lib/venv.sh"

ensure_venv "$venv" "pymavlink mavsdk" "pymavlink, mavsdk" "pymavlink==2.4.50" "mavsdk==4.1.0"

cd "$root"
bin="$(skyfollow_debug_bin "$venv/bin/python")"

timeout 600 "$venv/bin/python" "$here/pymavlink_check.py" --skyfollow "$bin"
timeout 300 "$venv/bin/python" "$here/mavsdk_check.py" --skyfollow "$bin"
