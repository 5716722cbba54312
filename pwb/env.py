"""The runtime environment: where the checkout is, which LLVM drjit uses, Mitsuba on demand.

drjit 1.5 (under Mitsuba 3.9) JIT-compiles its CPU variants with LLVM and aborts the whole
process ("Cannot select ... fminimum") when it picks up Debian 12's default LLVM 14 or 15.
Debian 12 ships LLVM 19 as ``libllvm19``; :func:`configure_llvm` points drjit at it through
``DRJIT_LIBLLVM_PATH``, which drjit reads once, when the LLVM backend first starts. So call it
(or :func:`import_mitsuba`, which does) before anything imports drjit or mitsuba.
``scripts/setup.sh`` installs the library.
"""

from __future__ import annotations

import logging
import os
import sys
from pathlib import Path

from pwb.errors import PwbError

log = logging.getLogger(__name__)

#: Debian 12's ``libllvm19`` package puts the shared library here.
LLVM19_PATH = "/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1"
#: The variable drjit reads to find its LLVM shared library.
LLVM_ENV_VAR = "DRJIT_LIBLLVM_PATH"
#: Monochrome (the cameras are IR, one channel), CPU JIT, differentiable.
MITSUBA_VARIANT = "llvm_ad_mono"

#: The checkout holding this package (meaningful for the editable install setup.sh makes).
REPO_ROOT = Path(__file__).resolve().parents[1]
#: The rig every command uses unless told otherwise.
DEFAULT_RIG = REPO_ROOT / "scenes" / "rigs" / "reference.toml"

_FIX = ("run `bash scripts/setup.sh` as root (it runs `apt-get install -y libllvm19`), "
        f"or set {LLVM_ENV_VAR} to an LLVM 19 shared library")


def configure_llvm(path: str | os.PathLike | None = None) -> str | None:
    """Point drjit at LLVM 19 unless the user already chose a library.

    Sets ``DRJIT_LIBLLVM_PATH`` to ``path`` (default :data:`LLVM19_PATH`) when that file
    exists and the variable is unset. Idempotent; an existing value is never overwritten.

    Returns
    -------
    str or None
        The library drjit will use (the variable's value), or None when it is unset and the
        LLVM 19 file is missing; drjit then falls back to its own search, which on Debian 12
        finds LLVM 14/15 and aborts.
    """
    current = os.environ.get(LLVM_ENV_VAR)
    if current:
        return current
    candidate = os.fspath(LLVM19_PATH if path is None else path)
    if not os.path.isfile(candidate):
        return None
    os.environ[LLVM_ENV_VAR] = candidate
    if "drjit" in sys.modules:
        # drjit reads the variable when its LLVM backend starts, which may already be too late.
        log.warning("drjit was imported before %s was set; if the LLVM backend is already "
                    "running it keeps its library", LLVM_ENV_VAR)
    log.debug("%s=%s", LLVM_ENV_VAR, candidate)
    return candidate


def import_mitsuba(variant: str = MITSUBA_VARIANT):
    """Import Mitsuba lazily, with LLVM configured and ``variant`` set.

    Returns
    -------
    module
        The ``mitsuba`` module with ``variant`` active.

    Raises
    ------
    PwbError
        LLVM 19 is missing (for an ``llvm_*`` variant), Mitsuba is not installed, or the
        variant cannot be set. The message says how to fix it.
    """
    lib = configure_llvm()
    if lib is None and variant.startswith("llvm"):
        # Importing on would not raise: drjit would abort the interpreter on LLVM 14/15.
        raise PwbError(f"LLVM 19 not found at {LLVM19_PATH} and {LLVM_ENV_VAR} is unset; "
                       f"Mitsuba's {variant} variant would abort on Debian's LLVM 14/15. "
                       f"Fix: {_FIX}")
    try:
        import mitsuba as mi
    except ImportError as e:
        raise PwbError(f"cannot import mitsuba ({e}). Fix: run `bash scripts/setup.sh` "
                       "(or `pip install -r requirements.lock` in the venv)") from e
    try:
        if mi.variant() != variant:
            mi.set_variant(variant)
    except Exception as e:  # ImportError for unknown variants, RuntimeError from the JIT
        raise PwbError(f"cannot set Mitsuba variant {variant!r}: {e}. Available variants: "
                       f"{', '.join(mi.variants())}. Fix: {_FIX}") from e
    return mi
