"""Exceptions of pwb. Each message names what is wrong and how to fix it."""

from __future__ import annotations


class PwbError(Exception):
    """Base class of every error pwb raises on purpose."""


class ConfigError(PwbError, ValueError):
    """A rig, scenario or settings file is malformed.

    The message names the file, the field and the fix:
    ``scenes/rigs/x.toml: [desk].width: must be a positive number, got -1. Fix: ...``
    """

    def __init__(self, path, field: str, problem: str, fix: str):
        self.path, self.field, self.problem, self.fix = str(path), field, problem, fix
        super().__init__(f"{path}: {field}: {problem}. Fix: {fix}")


class BackendError(PwbError, RuntimeError):
    """A backend cannot be opened or has failed (missing camera, unknown scheme, ...)."""


class FrameError(PwbError, ValueError):
    """A frame is unusable (wrong shape or dtype, corrupt file); the message says why."""
