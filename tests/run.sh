#!/usr/bin/env bash
# The test command: set up what the tests need, then run the whole suite.
#
#   bash tests/run.sh [ARGS FOR cargo test…]
#
# What it sets up, each step skipped when already done, nothing outside the repository but
# Debian's chromium (and python3-venv where Debian lacks it):
# - target/test-env/venv: a Python venv with the official MCAP reader (tests/requirements.txt).
#   A fresh Debian's system python3 refuses `pip install` (PEP 668), so the tests never use it.
# - tests/foxglove/node_modules: @mcap/core, the reader Foxglove is built on, and Foxglove Studio
#   1.48 with playwright-core, which drive Debian's chromium headless (tests/foxglove/setup.sh).
# - the `fleet` Python module (agents/python), built by maturin and installed into that venv.
# Then `cargo test --release --workspace`, with FLEET_TEST_PYTHON and FLEET_TEST_NODE naming them,
# and last, on their own, the tests that open every bundled scenario's log, and a running fleet's
# live view, in Foxglove Studio (tests/foxglove.rs; ignored by a plain `cargo test`). Arguments go to the first cargo test.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)

as_root() {
    if [ "$(id -u)" = 0 ]; then "$@"; elif command -v sudo >/dev/null; then sudo "$@"; else
        echo "tests/run.sh: need root (or sudo) to run: $*" >&2
        return 1
    fi
}

venv=$root/target/test-env/venv
stamp=$venv/.requirements
if ! cmp -s tests/requirements.txt "$stamp" 2>/dev/null; then
    echo "tests/run.sh: python venv with the MCAP reader -> target/test-env/venv"
    rm -rf "$venv"
    mkdir -p "$(dirname "$venv")"
    if ! python3 -m venv "$venv" 2>/dev/null; then
        # Debian ships venv (ensurepip) separately.
        rm -rf "$venv"
        echo "tests/run.sh: python3 -m venv failed; installing Debian's python3-venv"
        as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -q python3-venv >/dev/null ||
            { as_root apt-get update -q >/dev/null &&
                as_root env DEBIAN_FRONTEND=noninteractive apt-get install -y -q python3-venv >/dev/null; }
        python3 -m venv "$venv"
    fi
    "$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r tests/requirements.txt
    cp tests/requirements.txt "$stamp"
fi
"$venv/bin/python" -c 'import mcap, mcap_protobuf' ||
    { echo "tests/run.sh: the venv's MCAP reader does not import" >&2; exit 1; }

# The `fleet` Python module (agents/python: the agent runtime under a user's Python law), built
# from this source by maturin into the venv, as a user installs it (`pip install ./agents/python`
# builds the same wheel). Cargo makes it incremental: a second run rebuilds nothing.
echo "tests/run.sh: the fleet Python module (maturin) -> target/test-env/venv"
rm -rf target/test-env/wheels
"$venv/bin/maturin" build --release -m agents/python/Cargo.toml -o target/test-env/wheels
"$venv/bin/python" -m pip install --quiet --disable-pip-version-check --no-deps --force-reinstall \
    target/test-env/wheels/fleet-*.whl
"$venv/bin/python" -m fleet --version ||
    { echo "tests/run.sh: the venv's fleet module does not import" >&2; exit 1; }

bash tests/foxglove/setup.sh

export FLEET_TEST_PYTHON=$venv/bin/python
export FLEET_TEST_NODE=$root/tests/foxglove
# The Python module is a cdylib without libpython (maturin builds it, above): not a test target.
cargo test --release --workspace --exclude fleet-python "$@"
cargo test --release --workspace --exclude fleet-python --test tests -- --ignored --exact \
    foxglove::every_bundled_scenario_opens_in_foxglove_with_its_layout \
    foxglove::a_live_run_opens_in_foxglove_and_its_cars_move
