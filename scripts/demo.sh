#!/usr/bin/env bash
# Set up (fast when already done), then run the main job: `pwb run`, arguments passed on.
set -euo pipefail

cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/setup.sh
if [[ -z ${DRJIT_LIBLLVM_PATH:-} && -f /usr/lib/x86_64-linux-gnu/libLLVM.so.19.1 ]]; then
    export DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1
fi
exec .venv/bin/pwb run "$@"
