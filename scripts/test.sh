#!/usr/bin/env bash
# Set up (fast when already done), then run pytest; extra arguments go to pytest.
#   bash scripts/test.sh                 # everything
#   bash scripts/test.sh tests/pwb -k rig
set -euo pipefail

cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup.sh
# drjit reads this when it starts; pwb.env sets it too, but a test may import mitsuba first.
if [[ -z ${DRJIT_LIBLLVM_PATH:-} && -f /usr/lib/x86_64-linux-gnu/libLLVM.so.19.1 ]]; then
    export DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1
fi

rc=0
.venv/bin/python -m pytest "$@" || rc=$?
if [[ $rc -eq 5 ]]; then
    echo "test: error: pytest collected no tests (exit 5); check the paths and -k/-m filters" >&2
    exit 1
fi
exit "$rc"
