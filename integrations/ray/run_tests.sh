#!/usr/bin/env bash
# Tests of the Ray integration on a real local two-node cluster (started by the tests).
# Called by .ci/run; also runs on its own: bash integrations/ray/run_tests.sh [pytest args]
#
# Installs Ray from PyPI into a venv beside this file (POSEFIX_RAY_VENV to put it elsewhere),
# builds posefix --release unless POSEFIX_BIN names a binary.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
repo="$(cd "$here/../.." && pwd)"
venv="${POSEFIX_RAY_VENV:-$here/.venv}"

echo "== ray integration: venv $venv"
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
fi
# reinstall only when the requirements changed since the last install into this venv
if ! cmp -s "$here/requirements-test.txt" "$venv/.posefix-ray-requirements"; then
    "$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r "$here/requirements-test.txt"
    cp "$here/requirements-test.txt" "$venv/.posefix-ray-requirements"
fi
"$venv/bin/python" -c 'import ray; print("ray", ray.__version__)'
echo "== venv ready after ${SECONDS} s"

if [ -z "${POSEFIX_BIN:-}" ]; then
    # always: a no-op when up to date, and never a stale binary
    echo "== building posefix (release)"
    (cd "$repo" && cargo build --release --bin posefix)
    echo "== posefix built after ${SECONDS} s"
    export POSEFIX_BIN="$repo/target/release/posefix"
fi
echo "== posefix: $POSEFIX_BIN"

cd "$here"
export PYTHONPATH="$here${PYTHONPATH:+:$PYTHONPATH}"
export RAY_USAGE_STATS_ENABLED=0
# the tests start and stop their own cluster (killing only its processes, also on failure);
# -s: the runs' figures (logs, wall time, retries) go to the log
[ $# -gt 0 ] || set -- -s tests
exec "$venv/bin/python" -m pytest -p no:cacheprovider -ra "$@"
