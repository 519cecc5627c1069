#!/usr/bin/env bash
# The Python package's tests, as a fresh machine runs them: a new virtual
# environment, `pip install ./python[test]` (maturin comes from PyPI as the
# build backend and compiles the extension in release), then pytest,
# including the bit-for-bit test against the Rust crates (which needs cargo),
# then the crate's Rust unit tests.
#
# PY_VENV overrides the venv location (default python/.venv, recreated each
# run; PY_REUSE_VENV=1 keeps an existing one and only reinstalls the package).
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
venv="${PY_VENV:-$here/.venv}"

if [ "${PY_REUSE_VENV:-0}" != 1 ] || [ ! -x "$venv/bin/python" ]; then
    rm -rf "$venv"
    python3 -m venv "$venv"
fi
"$venv/bin/python" -m pip install -q --upgrade pip
"$venv/bin/python" -m pip install -q "$here[test]"
# From outside the source tree, so that `import skyfollow` is the installed
# package (python -c and -m put the current directory first on sys.path).
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
cd "$work"
"$venv/bin/python" -c "import gymnasium, skyfollow; gymnasium.make('skyfollow/Hallway-v0'); print('installed:', skyfollow.__file__)"
SKYFOLLOW_REQUIRE_REFERENCE=1 "$venv/bin/python" -m pytest -q -p no:cacheprovider "$here/tests"
# The crate's own unit tests (config merging), in release to reuse what the
# reference example built.
cargo test -q --release --manifest-path "$here/Cargo.toml"
