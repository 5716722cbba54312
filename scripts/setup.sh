#!/usr/bin/env bash
# Make this checkout runnable: LLVM 19 for drjit, a .venv with the locked packages, pwb
# installed in editable mode. Idempotent; a second run takes well under a second:
#   - apt is skipped when /usr/lib/x86_64-linux-gnu/libLLVM.so.19.1 exists (or
#     DRJIT_LIBLLVM_PATH names an existing file) and opencv-doc's sample data is there;
#   - pip is skipped when .venv/.setup-stamp holds the sha256 of requirements.lock +
#     pyproject.toml and pwb imports from this checkout.
# Environment: PYTHON (default python3, must be >= 3.11) creates the venv.
set -euo pipefail

cd "$(dirname "${BASH_SOURCE[0]}")/.."
ROOT=$(pwd -P)
LLVM19=/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1
VENV=.venv
STAMP=$VENV/.setup-stamp
PYTHON=${PYTHON:-python3}

say() { echo "setup: $*"; }
die() { echo "setup: error: $*" >&2; exit 1; }

apt_install() {  # apt_install PKG...: as root only; says how to get root otherwise
    if [[ $(id -u) -ne 0 ]]; then
        die "need apt-get install -y $*; run this script as root or with sudo"
    fi
    command -v apt-get >/dev/null || die "apt-get not found; install $* with your package manager"
    say "apt-get update"
    DEBIAN_FRONTEND=noninteractive apt-get update -qq
    say "apt-get install -y $*"
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "$@" >/dev/null
}

# 1. LLVM 19: drjit 1.5 aborts on Debian's LLVM 14/15 ("Cannot select ... fminimum").
if [[ -f $LLVM19 ]]; then
    say "LLVM 19 present ($LLVM19), skipping apt"
elif [[ -n ${DRJIT_LIBLLVM_PATH:-} && -f ${DRJIT_LIBLLVM_PATH} ]]; then
    say "using DRJIT_LIBLLVM_PATH=$DRJIT_LIBLLVM_PATH, skipping apt"
else
    apt_install libllvm19
    [[ -f $LLVM19 ]] || die "libllvm19 installed but $LLVM19 is missing"
    say "LLVM 19 installed"
fi

# 1b. OpenCV's sample photographs of a real lens (Debian's opencv-doc: examples/data/left*.jpg
#     and left_intrinsics.yml; Apache-2.0 / BSD-3-Clause) for the lens calibration tests.
#     Skipped when present; without root the tests that need them skip.
OPENCV_DATA=/usr/share/doc/opencv-doc/examples/data/left_intrinsics.yml
if [[ -f $OPENCV_DATA ]]; then
    say "opencv-doc sample data present, skipping apt"
elif [[ $(id -u) -eq 0 ]] && command -v apt-get >/dev/null; then
    apt_install opencv-doc
    [[ -f $OPENCV_DATA ]] || die "opencv-doc installed but $OPENCV_DATA is missing"
else
    say "note: opencv-doc not installed (needs root); the real-lens tests will skip"
fi

# 2. The virtual environment.
if [[ -x $VENV/bin/python ]] && "$VENV/bin/python" -c "" 2>/dev/null; then
    say "venv $VENV present"
else
    command -v "$PYTHON" >/dev/null || die "$PYTHON not found; install Python >= 3.11"
    "$PYTHON" -c 'import sys; sys.exit(sys.version_info < (3, 11))' \
        || die "$PYTHON is $("$PYTHON" -V 2>&1); pwb needs Python >= 3.11 (set PYTHON=...)"
    if ! "$PYTHON" -c 'import ensurepip, venv' 2>/dev/null; then
        apt_install python3-venv  # Debian splits venv/ensurepip out of python3
    fi
    say "creating $VENV with $("$PYTHON" -V 2>&1)"
    rm -f "$STAMP"
    "$PYTHON" -m venv --clear "$VENV"
fi

# 3. Packages, keyed on the lock and the project file.
want=$(cat requirements.lock pyproject.toml | sha256sum | cut -d' ' -f1)
have=$(cat "$STAMP" 2>/dev/null || true)
from_here() {  # does `import pwb` resolve to this checkout?
    "$VENV/bin/python" - "$ROOT" 2>/dev/null <<'PY'
import pathlib, sys
import pwb
sys.exit(pathlib.Path(pwb.__file__).resolve().parent != pathlib.Path(sys.argv[1]) / "pwb")
PY
}
PIP=("$VENV/bin/python" -m pip --disable-pip-version-check -q)
if [[ $want == "$have" ]] && from_here; then
    say "packages match requirements.lock + pyproject.toml (stamp $STAMP), skipping pip"
else
    rm -f "$STAMP"
    say "pip install -r requirements.lock"
    "${PIP[@]}" install -r requirements.lock
    say "pip install -e . --no-deps"
    "${PIP[@]}" install -e . --no-deps
    from_here || die "pwb does not import from $ROOT after pip install -e ."
    echo "$want" > "$STAMP"
    say "packages installed (stamp $STAMP)"
fi
# 3b. The compiled kernels (numba, cached in pwb/pointing/__pycache__ and
#     pwb/reconstruction/__pycache__): the pointing loop's, then the reconstruction's
#     (shadow polygons and visual hull), compiled here once rather than in the first
#     frame pair or capture; a loaded cache takes <1 s.
#     A failed compile stops setup (its traceback is above): nothing would run without it.
for kernels in pwb.pointing.jit pwb.reconstruction.jit; do
    out=$("$VENV/bin/python" -m "$kernels") \
        || die "compiling the kernels failed ($VENV/bin/python -m $kernels, traceback above);" \
               "if numba or llvmlite is broken, remove $VENV and run scripts/setup.sh again"
    say "$out"
done
# 4. three.js for `pwb view`'s page, from the npm registry at a pinned version (checked
#    against the registry's integrity hash) into a git-ignored folder beside the page, so
#    the page works offline. Skipped when that version is there.
THREE_VERSION=0.187.0
THREE_SHA512=Qiu7R+Cmh8CstZsY1uJOSWnVlfo7ZtNLV7mF8Jltk3LB3AtDu9cRZlcnRKkAk8Y4z6KKw35z7Y7Urd7jWY8etA==
THREE_DIR=pwb/view/static/vendor/three
THREE_FILES=(LICENSE build/three.module.js build/three.core.js
             examples/jsm/controls/OrbitControls.js examples/jsm/loaders/GLTFLoader.js
             examples/jsm/utils/BufferGeometryUtils.js examples/jsm/utils/SkeletonUtils.js
             examples/jsm/renderers/CSS2DRenderer.js)
if [[ $(cat "$THREE_DIR/.version" 2>/dev/null || true) == "$THREE_VERSION" ]]; then
    say "three.js $THREE_VERSION present ($THREE_DIR), skipping npm"
else
    if ! command -v npm >/dev/null; then
        apt_install npm
    fi
    tmp=$(mktemp -d)
    say "npm pack three@$THREE_VERSION"
    (cd "$tmp" && npm pack --silent "three@$THREE_VERSION" >/dev/null) \
        || die "npm pack three@$THREE_VERSION failed; check that registry.npmjs.org is reachable"
    tgz=$tmp/three-$THREE_VERSION.tgz
    got=$("$VENV/bin/python" -c 'import base64, hashlib, sys
print(base64.b64encode(hashlib.sha512(open(sys.argv[1], "rb").read()).digest()).decode())' "$tgz")
    [[ $got == "$THREE_SHA512" ]] || die "three-$THREE_VERSION.tgz has sha512 $got, not the pinned $THREE_SHA512"
    tar -xzf "$tgz" -C "$tmp" "${THREE_FILES[@]/#/package/}"
    rm -rf "$THREE_DIR"
    mkdir -p "$THREE_DIR"
    cp -r "$tmp/package/." "$THREE_DIR/"
    echo "$THREE_VERSION" > "$THREE_DIR/.version"
    rm -rf "$tmp"
    say "three.js $THREE_VERSION installed in $THREE_DIR"
fi

# 5. Chromium for the browser tests of `pwb view` (tests/pwb/view); without it they skip.
if command -v chromium >/dev/null; then
    say "chromium present ($(command -v chromium)), skipping apt"
elif [[ $(id -u) -eq 0 ]]; then
    apt_install chromium
else
    say "warning: chromium is missing and this is not root: the browser tests will skip" \
        "(sudo apt-get install chromium)"
fi
say "ready: $VENV/bin/pwb doctor checks the rest"
