"""Locks and checks on the files pwb writes: one writer at a time, no stray temporaries.

:func:`file_lock` serialises the read-modify-write of a file among pwb processes (the object
library, the calibration index); :func:`clean_stray_tmp` removes what a killed atomic writer
(:func:`pwb.recording.atomic_write_bytes`) left; :func:`check_writable` proves an output
folder can take files before a long run starts.
"""

from __future__ import annotations

import contextlib
import logging
import os
import tempfile
from pathlib import Path

from pwb.errors import PwbError

log = logging.getLogger(__name__)


class LockTimeout(PwbError):
    """Another process holds a file's lock for longer than we wait."""


@contextlib.contextmanager
def file_lock(path: str | Path, *, timeout_s: float = 30.0, what: str = ""):
    """Hold an exclusive lock on ``path`` (a read-modify-write of it) for the ``with`` block.

    The lock is ``fcntl.flock`` on a sibling ``.NAME.lock`` file: advisory, taken by every
    pwb writer of that file, released by the kernel when the holder exits or is killed (no
    stale locks). Inside the block, stray temporary files of killed writers of ``path``
    (``.NAME.*.tmp``) are removed: nobody else can be writing them.

    Raises
    ------
    LockTimeout
        The lock is still held after ``timeout_s``; the message names the file.
    """
    import fcntl
    import time

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lock = path.parent / f".{path.name}.lock"
    fh = open(lock, "a+")  # noqa: SIM115 - closed in finally
    try:
        end = time.monotonic() + timeout_s
        while True:
            try:
                fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if time.monotonic() > end:
                    raise LockTimeout(
                        f"{path}: another pwb process has been writing {what or 'it'} for "
                        f"over {timeout_s:.0f} s (lock {lock}). Wait for it to finish, or "
                        "stop it, then run this again") from None
                time.sleep(0.05)
        clean_stray_tmp(path)
        yield path
    finally:
        fh.close()  # releases the flock


def clean_stray_tmp(path: str | Path) -> list[Path]:
    """Remove ``.NAME.*.tmp`` files beside ``path`` left by a writer that was killed.

    Call only while no other writer of ``path`` can run (under :func:`file_lock`).
    """
    path = Path(path)
    gone = []
    for tmp in path.parent.glob(f".{path.name}.*.tmp"):
        try:
            tmp.unlink()
            gone.append(tmp)
        except OSError:
            pass
    if gone:
        log.info("removed %d stray temporary file(s) of %s", len(gone), path)
    return gone


def check_writable(folder: str | Path, what: str = "output") -> Path:
    """Make ``folder`` (and parents) and prove a file can be written there, before a long run.

    Raises
    ------
    PwbError
        It cannot be created or written (read-only, a file in the way, disk full); the
        message names it and what to do.
    """
    folder = Path(folder)
    try:
        if folder.exists() and not folder.is_dir():
            raise PwbError(f"{what} folder {folder} is a file; give a folder (--out DIR)")
        folder.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".pwb-write-check.", suffix=".tmp")
        try:
            os.write(fd, b"x" * 4096)
            os.fsync(fd)
        finally:
            os.close(fd)
            os.unlink(probe)
    except OSError as e:
        raise PwbError(f"{what} folder {folder} is not writable ({e.strerror or e}); give "
                       "a folder you can write to, or free disk space") from None
    return folder
