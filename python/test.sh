#!/usr/bin/env bash
# The Python package's tests: a virtualenv under target/ with the test requirements from
# PyPI, the extension built into it by maturin (on the workspace's target folder, so it
# reuses the dependencies `cargo test --release` compiled), then pytest.
# Run from anywhere; `cargo build --release` (or `cargo test --release`) must have built
# the `lifters` binary the agreement tests call.
set -euo pipefail
cd "$(dirname "$0")/.."
venv="${LIFTERS_VENV:-target/pyenv}"
python="${PYTHON:-python3}"
if [ ! -x "$venv/bin/python" ]; then
    "$python" -m venv "$venv"
fi
"$venv/bin/pip" install --quiet --disable-pip-version-check -r python/requirements-test.txt
VIRTUAL_ENV="$(cd "$venv" && pwd)" "$venv/bin/maturin" develop --release --quiet -m python/Cargo.toml
"$venv/bin/python" -m pytest -q python/tests "$@"
