# Shared by the test scripts that judge skyfollow with third-party Python
# packages (tests/airsim_conformance/run.sh, tests/mavlink/run.sh,
# tests/onnx/run.sh): source it, then call the functions. Bash only.
#
#   ensure_venv VENV "IMPORTS" "WHAT" PIP_ARGS... [-- PIP_ARGS...]
#       Creates the virtual environment VENV unless its python already
#       imports every module in IMPORTS (space-separated); then runs
#       `VENV/bin/pip install -q PIP_ARGS...`, once per `--`-separated
#       group, in order (a later group may need what an earlier one
#       installed). WHAT names the packages in the "creating" message.
#   skyfollow_debug_bin [PYTHON]
#       Builds the dev-profile skyfollow binary (`cargo build -p skyfollow
#       --bin skyfollow`, which `cargo test --workspace` has built in CI) and
#       prints its path (the workspace's target directory, as cargo
#       metadata says, CARGO_TARGET_DIR included). Run from the repository
#       root. PYTHON (default python3) reads cargo metadata's JSON.

ensure_venv() {
    local venv="$1" imports="$2" what="$3"
    shift 3
    local check="import ${imports// /, }"
    if "$venv/bin/python" -c "$check" 2>/dev/null; then
        return 0
    fi
    echo "creating $venv ($what)" >&2
    python3 -m venv "$venv"
    local group=()
    while [ "$#" -gt 0 ]; do
        if [ "$1" = -- ]; then
            if [ "${#group[@]}" -gt 0 ]; then "$venv/bin/pip" install -q "${group[@]}"; fi
            group=()
        else
            group+=("$1")
        fi
        shift
    done
    if [ "${#group[@]}" -gt 0 ]; then "$venv/bin/pip" install -q "${group[@]}"; fi
}

skyfollow_debug_bin() {
    local python="${1:-python3}" target_dir
    cargo build -q -p skyfollow --bin skyfollow
    target_dir="$(cargo metadata --format-version 1 --no-deps | "$python" -c 'import json, sys; print(json.load(sys.stdin)["target_directory"])')"
    echo "$target_dir/debug/skyfollow"
}
