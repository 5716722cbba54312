"""One check's outcome, as ``pwb doctor`` reports it (a leaf: the machine checks in
:mod:`pwb.doctor` and the rig bring-up in :mod:`pwb.bringup` both make them)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Check:
    """Outcome of one check.

    Attributes
    ----------
    name : str
        Short identifier, e.g. ``"llvm19-lib"``.
    ok : bool
        Whether it passed.
    detail : str
        What was found (a version, a path, the error).
    fix : str
        What to do when it failed; empty when it passed.
    """

    name: str
    ok: bool
    detail: str
    fix: str = ""
